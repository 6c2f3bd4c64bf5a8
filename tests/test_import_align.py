"""Forced alignment of GRID sentences with PocketSphinx onto the corpus's phone set (issue 12)."""
from pathlib import Path

import numpy as np
import pytest

from synthesis.corpus import PHONE_SET, Phone
from synthesis.corpus.importer.align import Aligner, AlignError, bound_ends, read_lexicon, to_pcm16k
from synthesis.corpus.importer.recordings import Recording, decode
from synthesis.corpus.importer.transcripts import read_transcript

GRID = Path(__file__).parent / "fixtures" / "grid"


@pytest.fixture(scope="module")
def bbaf2n():
    d = decode(Recording("bbaf2n", GRID / "bbaf2n.mkv"))
    return d.audio, d.rate, read_transcript(GRID / "bbaf2n.align")


def _words(labels):
    return [(w.label, w.start, w.end) for w in labels if w.label not in ("sil", "sp")]


def test_phones_and_words_cover_the_audio_in_the_corpus_phone_set(bbaf2n):
    audio, rate, t = bbaf2n
    phones, words = Aligner().align(audio, rate, t.words, where=Path("bbaf2n.align"))
    duration = len(audio) / rate
    for labs in (phones, words):
        assert labs[0].start == 0 and labs[-1].end == pytest.approx(duration)
        assert labs[0].label == "sil" and labs[-1].label == "sil"
        assert all(a.end == pytest.approx(b.start) for a, b in zip(labs, labs[1:]))
    assert {p.label for p in phones} <= PHONE_SET
    assert [w for w, _, _ in _words(words)] == t.words
    # from the transcript's words alone, every boundary within 60 ms of GRID's own
    ours = [(s, e) for _, s, e in _words(words)]
    assert np.abs(np.subtract(ours, t.times)).max() < 0.06


def test_keep_word_times_aligns_phones_inside_the_given_words(bbaf2n):
    audio, rate, t = bbaf2n
    phones, words = Aligner().align(audio, rate, t.words, where=Path("bbaf2n.align"), times=t.times)
    assert np.allclose([(s, e) for _, s, e in _words(words)], t.times)
    for w, s, e in _words(words):
        inside = [p for p in phones if p.start >= s - 1e-9 and p.end <= e + 1e-9]
        assert inside and inside[0].start == pytest.approx(s) and inside[-1].end == pytest.approx(e)
    assert [p.label for p in phones if p.label not in ("sil", "sp")][:3] == ["b", "ih", "n"]


def test_an_unknown_word_is_an_error_unless_the_lexicon_gives_it(bbaf2n, tmp_path):
    audio, rate, _ = bbaf2n
    words = ["bin", "blue", "at", "f", "twoo", "now"]
    with pytest.raises(AlignError, match=r"take\.txt: unknown word 'twoo': not in the CMU dictionary"):
        Aligner().align(audio, rate, words, where=Path("take.txt"))
    (tmp_path / "extra.dict").write_text(";;; our words\nTWOO  T UW1\n")
    phones, w = Aligner(read_lexicon(tmp_path / "extra.dict")).align(audio, rate, words, where=Path("take.txt"))
    assert [x for x, _, _ in _words(w)] == words


def test_a_transcript_far_too_long_for_the_audio_does_not_fit(bbaf2n):
    audio, rate, _ = bbaf2n
    with pytest.raises(AlignError, match="the transcript does not fit the audio"):
        Aligner().align(audio, rate, ["bin", "blue", "at", "f", "two", "now"] * 12, where=Path("x.txt"))
    with pytest.raises(AlignError, match=r"its words run from 0\.50 to 9\.00 s, the audio lasts 2\.98 s"):
        Aligner().align(audio, rate, ["bin"], where=Path("x.lab"), times=[(0.5, 9.0)])


def test_the_voice_activity_detector_bounds_the_sentences_two_ends():
    """pbac2p starts with "place": PocketSphinx alone gives its /p/ 70 ms of the leading silence and
    ends "please" 60 ms early; bounded by Silero VAD, both ends land within 10 ms of GRID's own."""
    import synthesis.corpus.importer.vad as vad

    d = decode(Recording("pbac2p", GRID / "pbac2p.mkv"))
    t = read_transcript(GRID / "pbac2p.align")
    phones, words = Aligner().align(d.audio, d.rate, t.words, where=Path("pbac2p.align"))
    spoken = _words(words)
    assert abs(spoken[0][1] - t.times[0][0]) < 0.01 and abs(spoken[-1][2] - t.times[-1][1]) < 0.01
    assert phones[1].label == "p" and phones[1].start == pytest.approx(spoken[0][1])
    assert phones[-2].end == pytest.approx(spoken[-1][2]) and phones[-1].label == "sil"
    span = vad.heard_span(to_pcm16k(d.audio, d.rate))
    assert span[0] == pytest.approx(spoken[0][1]) and span[1] == pytest.approx(spoken[-1][2])


def test_bounding_moves_only_the_ends_and_keeps_the_labels_covering_the_audio():
    P = lambda s, e, label: Phone(s, e, label)
    phones = [P(0.0, 0.6, "p"), P(0.6, 0.7, "l"), P(0.7, 1.0, "ey"), P(1.0, 1.2, "s"), P(1.2, 2.0, "sil")]
    words = [P(0.0, 1.2, "place"), P(1.2, 2.0, "sil")]
    new_phones, new_words = bound_ends(phones, words, 0.5, 1.5, 2.0)
    assert new_phones == [P(0.0, 0.5, "sil"), P(0.5, 0.6, "p"), *phones[1:3], P(1.0, 1.5, "s"), P(1.5, 2.0, "sil")]
    assert new_words == [P(0.0, 0.5, "sil"), P(0.5, 1.5, "place"), P(1.5, 2.0, "sil")]
    # a detector that heard the speech start after the first phone ended, or stop before the last began,
    # moves nothing at that end
    assert bound_ends(phones, words, 0.65, 0.95, 2.0) == (phones, words)
    # no leading silence where the speech starts at 0
    assert bound_ends(phones, words, 0.0, 1.2, 2.0) == (phones, words)
