"""A corpus's video rate may be rational (29.97 fps is 30000/1001) and is kept exactly (issue 12)."""
import json
from fractions import Fraction

import pytest

from synthesis.corpus import Corpus, CorpusError, fps_to_json, parse_fps


def _corpus(tmp_path, fps):
    (tmp_path / "corpus.json").write_text(json.dumps({"fps": fps, "audio_rate": 16000, "landmark_names": [],
                                                      "split": {"train": [], "val": [], "test": []}}))
    return Corpus(tmp_path)


def test_a_ratio_is_kept_exactly_and_a_whole_rate_stays_an_int(tmp_path):
    c = _corpus(tmp_path, "30000/1001")
    assert c.frame_rate == Fraction(30000, 1001) and c.fps == pytest.approx(29.97003)
    c = _corpus(tmp_path, 25)  # corpora written before rational rates
    assert c.frame_rate == 25 and c.fps == 25 and isinstance(c.fps, int)
    assert fps_to_json(Fraction(30000, 1001)) == "30000/1001" and fps_to_json(Fraction(25)) == 25
    assert parse_fps(29.97) == Fraction(2997, 100) and parse_fps("25") == 25


def test_a_bad_rate_is_refused_with_its_value():
    for bad in ("fast", 0, -25, "1/0", True):
        with pytest.raises(CorpusError, match="fps=.* must be a positive number"):
            parse_fps(bad)


def test_the_checker_accepts_a_ratio_and_names_a_bad_rate(tmp_path):
    from synthesis.corpus.check import check_corpus

    _corpus(tmp_path, "30000/1001")
    assert check_corpus(tmp_path)[0] == []
    _corpus(tmp_path, "fast")
    problems, _ = check_corpus(tmp_path)
    assert len(problems) == 1 and "fps='fast' must be a positive number" in str(problems[0])
