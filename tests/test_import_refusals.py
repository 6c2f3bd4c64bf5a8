"""``corpus import`` refuses each kind of bad recording by name and reason, and imports the rest (issue 12).

One import runs over a folder of three good GRID clips (two of speaker s1, and s2's original MPEG-1
``.mpg``) and one bad recording of each kind, made here from the fixture's real clips.
"""
import contextlib
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

GRID = Path(__file__).parent / "fixtures" / "grid"


@pytest.fixture(scope="module")
def refusals(tmp_path_factory):
    from synthesis import cli
    from synthesis.corpus.importer.recordings import Recording, decode
    from synthesis.media import write_mp4

    src = tmp_path_factory.mktemp("src")
    for name in ("bbaf2n.mkv", "bbaf2n.align", "pbac2p.mkv", "pbac2p.align", "swwp2s.mpg", "swwp2s.align"):
        shutil.copy(GRID / name, src / name)
    clip = decode(Recording("bbaf2n", GRID / "bbaf2n.mkv"))
    sentence = "bin blue at f two now\n"
    grey = np.full_like(clip.frames, 128)

    write_mp4(src / "noface.mp4", grey, fps=clip.fps, audio=clip.audio, rate=clip.rate)
    write_mp4(src / "nosound.mp4", clip.frames, fps=clip.fps)
    write_mp4(src / "silent.mp4", clip.frames, fps=clip.fps, audio=np.zeros_like(clip.audio), rate=clip.rate)
    for stem in ("noface", "nosound", "silent"):
        (src / f"{stem}.txt").write_text(sentence)
    write_mp4(src / "untranscribed.mp4", clip.frames, fps=clip.fps, audio=clip.audio, rate=clip.rate)
    shutil.copy(src / "untranscribed.mp4", src / "unknownword.mp4")
    (src / "unknownword.txt").write_text("bin blue at f two zorblaxian\n")
    shutil.copy(src / "untranscribed.mp4", src / "misfit.mp4")
    (src / "misfit.txt").write_text(" ".join(["place green by the seven bright boats again"] * 8) + "\n")
    (src / "broken.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 40)
    (src / "broken.txt").write_text(sentence)
    for sub in ("take1", "take2"):
        (src / sub).mkdir()
        shutil.copy(src / "untranscribed.mp4", src / sub / "twin.mp4")
    (src / "twin.txt").write_text(sentence)

    out = tmp_path_factory.mktemp("out") / "corpus"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        rc = cli.main(["corpus", "import", str(src), str(out), "--workers", "1"])
    return {"src": src, "out": out, "rc": rc, "stdout": stdout.getvalue(), "stderr": stderr.getvalue()}


def _line(refusals, name):
    """The one reported line about the file ``name``."""
    lines = [ln for ln in refusals["stdout"].splitlines() if Path(ln.split(": ")[0]).name == name]
    assert len(lines) == 1, refusals["stdout"]
    return lines[0].split(": ", 1)[1]


def test_a_video_without_a_face_is_refused(refusals):
    assert _line(refusals, "noface.mp4").startswith("no face found in any of the 74 frames")


def test_a_video_without_sound_is_refused(refusals):
    assert _line(refusals, "nosound.mp4").startswith("no sound (no audio stream")


def test_a_silent_sound_track_is_refused(refusals):
    assert _line(refusals, "silent.mp4") == "no sound (the audio track is silent)"


def test_a_recording_without_a_transcript_is_refused(refusals):
    assert _line(refusals, "untranscribed.mp4").startswith("no transcript (no untranscribed.txt")


def test_an_unknown_word_is_named_with_its_file(refusals):
    reason = _line(refusals, "unknownword.txt")
    assert reason.startswith("unknown word 'zorblaxian': not in the CMU dictionary")
    assert "--lexicon" in reason


def test_a_transcript_that_does_not_fit_the_audio_is_refused(refusals):
    assert _line(refusals, "misfit.txt").startswith("the transcript does not fit the audio")


def test_a_file_that_does_not_decode_is_refused(refusals):
    assert _line(refusals, "broken.mp4").startswith("does not decode")


def test_two_recordings_with_one_stem_are_both_refused(refusals):
    lines = [ln for ln in refusals["stdout"].splitlines() if "twin.mp4" in ln.split(": ")[0]]
    assert len(lines) == 2 and all("duplicate stem 'twin'" in ln for ln in lines)
    assert not (refusals["out"] / "twin").exists()


def test_the_good_recordings_are_imported_and_the_summary_counts_both(refusals):
    from synthesis.corpus import Corpus
    from synthesis.corpus.check import check_corpus

    assert refusals["rc"] == 0
    corpus = Corpus(refusals["out"])
    assert sorted(corpus.ids()) == ["bbaf2n", "pbac2p", "swwp2s"]
    assert "imported 3 recordings (0 already there)" in refusals["stderr"]
    assert "refused 9" in refusals["stderr"]
    report = json.loads((refusals["out"] / "import_report.json").read_text())
    assert report["imported"] == 3 and len(report["refused"]) == 9
    problems, _ = check_corpus(refusals["out"])
    assert problems == []


def test_the_import_report_counts_each_kind_of_refusal_and_names_its_first_file(refusals, capsys):
    import argparse

    from synthesis.corpus.importer.report import cmd_report

    cmd_report(argparse.Namespace(corpus=str(refusals["out"]), reference=None, figures=None))
    rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("refused ")]
    assert sum(int(ln.split()[1].rstrip(":")) for ln in rows) == 9
    twins = [ln for ln in rows if "duplicate stem" in ln]
    assert len(twins) == 1 and twins[0].split()[1] == "2:" and "; the first: " in twins[0]
    assert "twin.mp4" in twins[0].split("; the first: ")[1]


def test_nothing_half_written_is_left(refusals):
    out = refusals["out"]
    names = {p.name for p in out.iterdir()}
    assert names == {"bbaf2n", "pbac2p", "swwp2s", "corpus.json", "import_report.json"}


def test_an_original_grid_mpg_is_read_with_its_sound_in_step(refusals):
    """GRID's own MPEG-1 program stream with MP2 sound: 75 frames and 2.98 s of sound, one time line."""
    from synthesis.corpus import Corpus, read_lab
    from synthesis.media import probe_mp4

    corpus = Corpus(refusals["out"])
    lm = corpus.landmarks("swwp2s")
    audio, rate = corpus.audio("swwp2s")
    assert len(lm) == 74 and abs(len(audio) / rate - 74 / 25) < 1 / 25
    info = probe_mp4(corpus.path("swwp2s", "video.mp4"))
    assert (info.width, info.height, info.frames, info.video_codec, info.audio_codec) == (360, 288, 74, "h264", "aac")
    words = [w.label for w in read_lab(corpus.path("swwp2s", "words.lab")) if w.label not in ("sil", "sp")]
    assert words == ["set", "white", "with", "p", "two", "soon"]


def test_an_out_holding_something_else_is_never_touched(tmp_path):
    from synthesis.corpus.importer.build import ImportError_, import_corpus

    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    with pytest.raises(ImportError_, match="is not empty and holds no import of recordings"):
        import_corpus(GRID, out, workers=1, progress=False)
    assert [p.name for p in out.iterdir()] == ["thesis.tex"] and (out / "thesis.tex").read_text() == "precious"
