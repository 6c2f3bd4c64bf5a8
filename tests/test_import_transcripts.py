"""Transcripts of recordings: GRID .align, Praat TextGrid, HTK .lab, plain text, and GRID's file-name grammar."""
from pathlib import Path

import pytest

from synthesis.corpus.importer.transcripts import (
    TranscriptError,
    grid_sentence,
    read_transcript,
)

GRID = Path(__file__).parent / "fixtures" / "grid"


def test_a_grid_align_file_gives_its_words_and_times_in_seconds():
    t = read_transcript(GRID / "bbaf2n.align")
    assert t.words == ["bin", "blue", "at", "f", "two", "now"]
    assert t.times[0] == (23750 / 25000, 29500 / 25000)  # 1/25,000 s units
    assert t.text == "bin blue at f two now"


def test_a_grid_name_spells_its_sentence_and_other_names_spell_none():
    assert grid_sentence("bbaf2n") == ["bin", "blue", "at", "f", "two", "now"]
    assert grid_sentence("swwp2s") == ["set", "white", "with", "p", "two", "soon"]
    assert grid_sentence("lgizzp") == ["lay", "green", "in", "z", "zero", "please"]
    assert grid_sentence("bbaw2n") is None  # w is not among GRID's letters
    assert grid_sentence("take01") is None and grid_sentence("bbaf2") is None


def test_a_textgrid_gives_its_words_tier_without_silences(tmp_path):
    path = tmp_path / "take.TextGrid"
    path.write_text('''File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 2.5
tiers? <exists>
size = 2
item []:
    item [1]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 2.5
        intervals: size = 1
        intervals [1]:
            xmin = 0
            xmax = 2.5
            text = "x"
    item [2]:
        class = "IntervalTier"
        name = "words"
        xmin = 0
        xmax = 2.5
        intervals: size = 4
        intervals [1]:
            xmin = 0
            xmax = 0.5
            text = ""
        intervals [2]:
            xmin = 0.5
            xmax = 1.25
            text = "Hello,"
        intervals [3]:
            xmin = 1.25
            xmax = 2.0
            text = "READ(2)"
        intervals [4]:
            xmin = 2.0
            xmax = 2.5
            text = "sil"
''')
    t = read_transcript(path)
    assert t.words == ["hello", "read"] and t.times == [(0.5, 1.25), (1.25, 2.0)]


def test_an_htk_lab_and_a_text_file(tmp_path):
    (tmp_path / "a.lab").write_text("0 5000000 sil\n5000000 9000000 good\n9000000 14000000 day\n")
    t = read_transcript(tmp_path / "a.lab")
    assert t.words == ["good", "day"] and t.times == [(0.5, 0.9), (0.9, 1.4)]
    (tmp_path / "b.txt").write_text("The birch canoe slid on the smooth planks.\n")
    t = read_transcript(tmp_path / "b.txt")
    assert t.words == ["the", "birch", "canoe", "slid", "on", "the", "smooth", "planks"] and t.times is None
    assert t.text == "The birch canoe slid on the smooth planks."


def test_bad_transcripts_are_refused_with_file_and_reason(tmp_path):
    (tmp_path / "empty.txt").write_text("  \n")
    with pytest.raises(TranscriptError, match=r"empty\.txt: no words"):
        read_transcript(tmp_path / "empty.txt")
    (tmp_path / "bad.align").write_text("0 100 sil\nzero ten word\n")
    with pytest.raises(TranscriptError, match=r"bad\.align:2: expected 'start end word'"):
        read_transcript(tmp_path / "bad.align")
    (tmp_path / "bad.TextGrid").write_text("not a textgrid")
    with pytest.raises(TranscriptError, match="not a Praat TextGrid"):
        read_transcript(tmp_path / "bad.TextGrid")
