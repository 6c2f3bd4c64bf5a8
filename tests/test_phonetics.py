"""The demo talker's phonetics: pronunciation, the ARPAbet -> VocalTractLab mapping, prosody, F0."""
from __future__ import annotations

import numpy as np
import pytest

from synthesis.corpus import CONSONANTS, PHONE_SET, VOWELS
from synthesis.corpus.demo_talker import phonetics as ph
from synthesis.corpus.demo_talker.build import gestural_score, harvard_sentences, set_f0_tier, split_of


def _score(tmp_path, symbols):
    segs = [ph.Segment("x", d, vtl=(s,) if s else ()) for s, d in symbols]
    return gestural_score(segs, tmp_path)


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """The score of /a a/ with the second /a/ as long as /X a/ together: what an ignored X leaves
    (VocalTractLab adds the time of a symbol it drops to the next segment)."""
    return _score(tmp_path_factory.mktemp("vtl"), [("", 0.1), ("a", 0.15), ("a", 0.23), ("", 0.1)])


def test_the_gesture_test_detects_a_silently_ignored_symbol(tmp_path, baseline):
    for ignored in ("w", "V", "{", "eI"):  # VOCALTRACTLAB.md: dropped without a word
        assert _score(tmp_path, [("", 0.1), ("a", 0.15), (ignored, 0.08), ("a", 0.15), ("", 0.1)]) == baseline


@pytest.mark.parametrize("symbol", sorted({s for t in ph.ARPABET_TO_VTL.values() for s in t} | set(ph.UNSTRESSED_AH)))
def test_every_emitted_symbol_makes_its_own_gesture(tmp_path, baseline, symbol):
    score = _score(tmp_path, [("", 0.1), ("a", 0.15), (symbol, 0.08), ("a", 0.15), ("", 0.1)])
    assert score != baseline, f"VocalTractLab ignores {symbol!r}"


def test_every_english_phone_is_mapped_to_supported_symbols():
    for phone in VOWELS + CONSONANTS:
        assert ph.ARPABET_TO_VTL[phone], phone
    assert ph.ARPABET_TO_VTL["w"] == ("u",)  # rounds and protrudes the lips
    for phone in ("r", "er"):  # JD3's r is a uvular fricative: never used
        assert not {"r", "R"} & set(ph.ARPABET_TO_VTL[phone])
    for diphthong in ("aw", "ay", "ey", "ow", "oy"):
        assert len(ph.ARPABET_TO_VTL[diphthong]) == 2


def test_a_diphthong_becomes_two_targets_that_share_its_duration():
    segs = [ph.Segment("ay", 0.2, 1, 0, ("a", "I"))]
    lines = ph.segment_file_lines(segs)
    assert lines == ["name = a; duration_s = 0.110000;", "name = I; duration_s = 0.090000;"]


def test_pronunciation_comes_from_cmudict_and_a_missing_word_is_named():
    assert ph.pronounce("birch") == ["B", "ER1", "CH"]
    with pytest.raises(ph.PhoneticsError, match="word 'zorbling' is not in the pronouncing dictionary"):
        ph.check_sayable("The zorbling sat.")


def test_segments_have_sil_at_the_ends_and_an_sp_at_a_comma():
    segs = ph.segments_for("We won, too.", np.random.default_rng(0))
    labels = [s.label for s in segs]
    assert labels == ["sil", "w", "iy", "w", "ah", "n", "sp", "t", "uw", "sil"]
    sp = segs[labels.index("sp")]
    assert ph.PAUSE_S[0] <= sp.duration <= ph.PAUSE_S[1]
    assert all(s.label in PHONE_SET for s in segs)


def test_stress_and_phrase_final_position_lengthen_vowels():
    rng = lambda: np.random.default_rng(1)  # noqa: E731
    ph_spread = ph.DURATION_SPREAD
    try:
        ph.DURATION_SPREAD = 0.0  # no seeded variation: the model alone
        segs = ph.segments_for("Cat cat cat.", rng())
    finally:
        ph.DURATION_SPREAD = ph_spread
    vowels = [s.duration for s in segs if s.label == "ae"]
    assert vowels[0] == vowels[1] < vowels[2]  # the last one is phrase-final
    assert vowels[2] == pytest.approx(ph.INTRINSIC_S["ae"] * ph.STRESS_FACTOR[1] * ph.PHRASE_FINAL_FACTOR, abs=1e-4)


def test_about_a_quarter_of_the_harvard_sentences_have_a_pause_some_longer_than_the_audio_window():
    sentences = harvard_sentences()
    assert len(sentences) == 720
    with_sp, pauses = 0, []
    for i, text in enumerate(sentences):
        segs = ph.segments_for(text, np.random.default_rng([0, i + 1]))
        sp = [s.duration for s in segs if s.label == "sp"]
        with_sp += bool(sp)
        pauses += sp
    assert 0.18 <= with_sp / len(sentences) <= 0.32
    assert min(pauses) >= 0.1 and max(pauses) <= 0.6
    assert sum(p > 0.34 for p in pauses) >= 10  # longer than the SW-DNN's 340 ms audio window


def test_the_f0_contour_declines_accents_stressed_vowels_and_falls_at_the_end():
    rng = np.random.default_rng(3)
    segs = ph.segments_for("The birch canoe slid on the smooth planks.", rng)
    f0 = ph.f0_targets(segs, rng)
    assert len(f0) == len(segs) and [d for _, d in f0] == [s.duration for s in segs]
    st = np.array([v for v, _ in f0])
    assert st.max() - st.min() > 3  # not monotone
    assert st[-1] < ph.F0_BASE_ST - 2  # the final fall
    stressed = [v for (v, _), s in zip(f0, segs[:-3]) if s.stress == 1]
    unstressed = [v for (v, _), s in zip(f0, segs[:-3]) if s.stress == 0]
    assert np.mean(stressed) > np.mean(unstressed)


def test_the_f0_tier_replaces_the_default_one(tmp_path):
    segs = ph.segments_for("Bob saw a map.", np.random.default_rng(0))
    score = gestural_score(segs, tmp_path)
    new = set_f0_tier(score, [(81.5, 0.5), (77.0, 0.7)])
    tier = new.split('type="f0-gestures"')[1].split("</gesture_sequence>")[0]
    assert tier.count("<gesture ") == 2 and 'value="81.500000"' in tier and 'duration_s="0.700000"' in tier
    assert new.replace(tier, "") == score.replace(score.split('type="f0-gestures"')[1].split("</gesture_sequence>")[0], "")


@pytest.mark.parametrize("n, sizes", [(720, (520, 100, 100)), (6, (4, 1, 1)), (150, (108, 21, 21)), (3, (1, 1, 1))])
def test_the_split_is_the_papers(n, sizes):
    utts = [f"utt{i:04d}" for i in range(1, n + 1)]
    s = split_of(utts, seed=0)
    assert (len(s["train"]), len(s["val"]), len(s["test"])) == sizes
    assert sorted(s["train"] + s["val"] + s["test"]) == utts
    assert split_of(utts, seed=0) == s and (n < 10 or split_of(utts, seed=1) != s)
