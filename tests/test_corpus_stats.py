"""`corpus stats`: the size of a corpus, its pauses and the lip table; the figures."""
from __future__ import annotations

import json
import shutil

from synthesis.cli import main
from synthesis.corpus import Corpus
from synthesis.corpus.stats import PHONE_CLASSES, lip_table, open_corpus


def test_the_lip_table_shows_the_face_following_the_speech(tiny_corpus):
    table = lip_table(Corpus(tiny_corpus))
    assert list(table) == list(PHONE_CLASSES) and all(row["frames"] > 0 for row in table.values())
    assert table["bilabial /p b m/"]["opening_px"] < table["open vowel /aa ae ah ao/"]["opening_px"] / 4
    assert table["rounded /uw ow w/"]["width_px"] < table["spread /iy/"]["width_px"]
    assert table["rest sil"]["opening_median_px"] < 1.0


def test_stats_prints_size_pauses_and_the_table(tiny_corpus, capsys):
    assert main(["corpus", "stats", str(tiny_corpus)]) == 0
    out = capsys.readouterr().out
    assert "6 utterances (train 4, val 1, test 1)" in out
    assert "pauses: 1 of 6 sentences (16.7 %) have an sp" in out
    assert "below 0.25: yes" in out and "narrower: yes" in out


def test_stats_reads_a_build_in_progress(tiny_corpus, tmp_path):
    root = tmp_path / "c"
    shutil.copytree(tiny_corpus, root)
    build = json.loads((root / "corpus.json").read_text())["build"]
    (root / "corpus.json").unlink()
    (root / ".build.json").write_text(json.dumps(build))
    shutil.rmtree(root / "utt0003")
    c, in_progress = open_corpus(root)
    assert in_progress and c.ids() == ["utt0001", "utt0002", "utt0004", "utt0005", "utt0006"]


def test_figures_need_each_class_in_the_utterance(tiny_corpus, tmp_path, capsys):
    # "Pam ate the plum." has an open vowel and bilabials but no rounded vowel
    assert main(["corpus", "stats", str(tiny_corpus), "--figures", str(tmp_path), "--utt", "utt0003"]) == 2
    assert "utt0003/phones.lab: no rounded vowel (uw ow) to show" in capsys.readouterr().err
