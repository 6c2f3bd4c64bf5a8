"""Corpora: the format on disk (:mod:`.format`, re-exported here), its checker (:mod:`.check`), its
statistics (:mod:`.stats`) and the sources that write one: the demo talker (:mod:`.demo_talker`) and the
importer of recordings (:mod:`.importer`)."""
from synthesis.corpus.format import (  # noqa: F401
    CONSONANTS,
    HTK_UNITS_PER_S,
    PHONE_SET,
    SILENCES,
    SPLITS,
    VOWELS,
    Corpus,
    CorpusError,
    Phone,
    choose_sentences,
    fps_to_json,
    lip_opening,
    parse_fps,
    read_lab,
    rest_frames,
    speech_span,
    write_lab,
)
