"""``synthesis experiment agreement``: the demo talker says another corpus's aligned phones with their timing,
and its lip opening is held to that corpus's talker's."""
import json
import shutil

import pandas as pd
import pytest

from synthesis.corpus import Corpus, Phone, write_lab
from synthesis.corpus.demo_talker import phonetics


def test_timed_segments_keep_the_alignments_phones_and_durations_and_the_dictionarys_stress():
    phones = [Phone(0.0, 0.3, "sil"), Phone(0.3, 0.38, "r"), Phone(0.38, 0.5, "ey"), Phone(0.5, 0.6, "z"),
              Phone(0.6, 0.7, "sp"), Phone(0.7, 0.8, "w"), Phone(0.8, 0.95, "ay"), Phone(0.95, 1.05, "z")]
    words = [Phone(0.0, 0.3, "sil"), Phone(0.3, 0.6, "rays"), Phone(0.6, 0.7, "sp"), Phone(0.7, 1.05, "wise")]
    segs = phonetics.timed_segments(phones, words)
    assert [s.label for s in segs] == ["sil", "r", "ey", "z", "sp", "w", "ay", "z", "sil"]
    # the alignment's durations; a closing silence after its end, so no phone moves
    assert [s.duration for s in segs][:-1] == pytest.approx([0.3, 0.08, 0.12, 0.1, 0.1, 0.1, 0.15, 0.1])
    assert segs[-1].duration == pytest.approx(0.05)
    assert [s.word for s in segs[1:4]] == [0, 0, 0] and [s.word for s in segs[5:8]] == [1, 1, 1]
    assert segs[2].stress == 1 and segs[2].vtl == ("e", "I")
    # "ah" unstressed in the dictionary is the schwa; a word aligned otherwise than it says gets stress 1
    about = phonetics.timed_segments([Phone(0, 0.1, "ah"), Phone(0.1, 0.2, "b"), Phone(0.2, 0.4, "aw"),
                                      Phone(0.4, 0.5, "t")], [Phone(0, 0.5, "about")])
    assert about[0].stress == 0 and about[0].vtl == phonetics.UNSTRESSED_AH
    odd = phonetics.timed_segments([Phone(0, 0.1, "ah"), Phone(0.1, 0.3, "aw")], [Phone(0, 0.3, "about")])
    assert odd[0].stress == 1 and odd[0].vtl == ("6",)
    with pytest.raises(phonetics.PhoneticsError, match="'xx' at 0.10 s"):
        phonetics.timed_segments([Phone(0, 0.1, "ah"), Phone(0.1, 0.2, "xx")], [])


@pytest.mark.slow
def test_the_demo_talker_saying_its_own_alignment_again_agrees_with_its_lips_and_a_rerun_resumes(
        tiny_corpus, tmp_path, monkeypatch, capsys):
    """The demo talker re-saying its own sentences with their own timing moves its lips as it did (r near 1,
    whatever the new F0 contour); an alignment it cannot say is skipped with its reason and the other
    sentences go on; a rerun synthesises nothing again."""
    from synthesis.cli import main
    from synthesis.corpus.demo_talker import build

    voice = tmp_path / "voice"
    shutil.copytree(tiny_corpus, voice)
    meta = json.loads((voice / "corpus.json").read_text())
    keep = meta["split"]["train"][:3]
    meta["split"] = {"train": keep[:1], "val": keep[1:2], "test": keep[2:]}
    (voice / "corpus.json").write_text(json.dumps(meta))
    bad = Corpus(voice).phones(keep[2])
    write_lab(voice / keep[2] / "phones.lab", [bad[0], Phone(bad[1].start, bad[1].end, "xx"), *bad[2:]])

    out = tmp_path / "out"
    assert main(["experiment", "agreement", "--voice", str(voice), "--out", str(out), "--workers", "1"]) == 0
    sentences = pd.read_csv(out / "agreement-sentences.csv", keep_default_na=False)
    assert list(sentences.columns) == ["voice", "utt", "lip_r", "envelope_r", "error"]
    ok = sentences[sentences["error"] == ""]
    assert sorted(ok["utt"]) == sorted(keep[:2])
    assert (ok["lip_r"].astype(float) > 0.95).all()
    assert "'xx'" in sentences.loc[sentences["utt"] == keep[2], "error"].item()
    table = pd.read_csv(out / "agreement.csv")
    assert list(table.columns) == ["voice", "sentences", "skipped", "lip_r", "lip_r_se", "envelope_r"]
    row = table.iloc[0]
    assert (row["voice"], row["sentences"], row["skipped"]) == (meta["name"], 2, 1)
    assert row["lip_r"] == pytest.approx(ok["lip_r"].astype(float).mean(), abs=1e-4)
    assert row["envelope_r"] == pytest.approx(ok["envelope_r"].astype(float).mean(), abs=1e-4)
    assert meta["name"] in capsys.readouterr().out

    def must_not_run(*a, **k):
        raise AssertionError("a finished sentence was synthesised again")

    monkeypatch.setattr(build, "say_timed", must_not_run)
    assert main(["experiment", "agreement", "--voice", str(voice), "--out", str(out), "--workers", "1"]) == 0
    assert pd.read_csv(out / "agreement.csv").equals(table)
    assert len(pd.read_csv(out / "agreement-sentences.csv")) == 3


def test_agreement_refuses_a_results_file_of_another_kind(tiny_corpus, tmp_path):
    from synthesis.objective.agreement import experiment_agreement
    from synthesis.objective.experiments import ExperimentError

    out = tmp_path / "out"
    out.mkdir()
    (out / "agreement-sentences.csv").write_text("model,voice\r\nx,y\r\n")
    with pytest.raises(ExperimentError, match="agreement-sentences.csv: not a file of this experiment"):
        experiment_agreement([Corpus(tiny_corpus)], out, workers=1, progress=False)
    assert (out / "agreement-sentences.csv").read_bytes() == b"model,voice\r\nx,y\r\n"
    assert not (out / "agreement.csv").exists()
