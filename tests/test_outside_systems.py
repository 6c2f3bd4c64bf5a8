"""Other people's systems as conditions of ``evaluate`` (``--params``, ``--landmarks``, ``--videos``) on the
tiny corpus: each kind read and measured the way the corpus's own conditions are, the worked example of
docs/own-system.md run through it, and every kind of bad input refused naming the file, costing only
itself."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from synthesis.objective.outside import OutsideError, parse_outside

pytestmark = pytest.mark.slow

DOCS = Path(__file__).resolve().parent.parent / "docs"


@pytest.fixture(scope="module")
def corpus(tiny_features):
    from synthesis.corpus import Corpus

    return Corpus(tiny_features)


@pytest.fixture(scope="module")
def aam(corpus):
    from synthesis.features.aam import AAM

    return AAM.load(corpus.aam_path)


def folder(tmp_path, name, files: dict[str, object]) -> Path:
    """A folder of one file per utterance: .npy arrays, or bytes / text under their own file names."""
    d = tmp_path / name
    d.mkdir()
    for fname, content in files.items():
        if isinstance(content, np.ndarray):
            np.save(d / fname, content)
        else:
            (d / fname).write_bytes(content if isinstance(content, bytes) else content.encode())
    return d


def evaluate(corpus, tmp_path, **kinds):
    from synthesis.objective.evaluate import evaluate

    outside = parse_outside({k: [f"{n}={d}" for n, d in v.items()] for k, v in kinds.items()})
    return evaluate(corpus, [], tmp_path / "eval", outside=outside)


def rows(summary):
    return {r["condition"]: r for r in summary["table2"]}


def test_each_kind_is_measured_like_the_corpus_own_conditions(corpus, aam, tmp_path):
    from synthesis.media import write_mp4
    from synthesis.trajectories import encode

    utts = corpus.ids("test")
    gt = {u: corpus.visual(u) for u in utts}
    tracked = {u: corpus.landmarks(u)[: len(gt[u])] for u in utts}
    json_gt = {f"{u}.json": encode("json", gt[u], fps=float(corpus.fps), aam=aam,
                                   landmark_names=corpus.meta["landmark_names"]) for u in utts}
    videos = tmp_path / "videos"
    videos.mkdir()
    for u in utts:  # the recording itself, re-encoded as another system's video would be
        from synthesis.media import read_video_frames

        audio, rate = corpus.audio(u)
        write_mp4(videos / f"{u}.mp4", read_video_frames(corpus.path(u, "video.mp4")), fps=corpus.fps,
                  audio=audio, rate=rate)
    summary = evaluate(corpus, tmp_path,
                       params={"COPY": folder(tmp_path, "copy", {f"{u}.npy": gt[u] for u in utts}),
                               "COPY-JSON": folder(tmp_path, "copyjson", json_gt)},
                       landmarks={"TRACKED": folder(tmp_path, "tracked", {f"{u}.npy": tracked[u] for u in utts}),
                                  "GT-POINTS": folder(tmp_path, "gtpoints", json_gt)},
                       videos={"VIDEO": videos})
    t = rows(summary)
    assert summary["refused"] == []
    assert t["COPY"]["mse"] == pytest.approx(0, abs=1e-6) and t["COPY-JSON"]["mse"] == pytest.approx(0, abs=1e-6)
    assert t["TRACKED"]["lmd_px"] == pytest.approx(0, abs=1e-4)  # the tracked points are the truth lmd measures
    assert np.isnan(t["TRACKED"]["mse"]) and np.isnan(t["TRACKED"]["cc"])  # no parameters of its own
    # GT's parameters as the JSON's landmarks, put at the recording's pose: GT's own lip error
    assert t["GT-POINTS"]["lmd_px"] == pytest.approx(t["COPY"]["lmd_px"], abs=0.05)
    # dlib misreads the demo talker's drawn face (its landmarks come from its renderer): a video is tracked
    # and measured, and on a real face lands within the tracker's noise (test_import_grid_end_to_end.py)
    assert np.isfinite(t["VIDEO"]["lmd_px"]) and np.isnan(t["VIDEO"]["mse"])
    assert summary["outside"] == {"COPY": "params", "COPY-JSON": "params", "TRACKED": "landmarks",
                                  "GT-POINTS": "landmarks", "VIDEO": "videos"}
    table = (tmp_path / "eval" / "table2.csv").read_text()
    assert all(name in table for name in ("COPY", "TRACKED", "VIDEO"))


def test_the_worked_example_runs_through_evaluate_without_a_model(corpus, tmp_path):
    sys.path.insert(0, str(DOCS))
    try:
        import own_system_example
    finally:
        sys.path.remove(str(DOCS))
    own_system_example.main(str(corpus.root), str(tmp_path / "loudness"))
    summary = evaluate(corpus, tmp_path, landmarks={"LOUDNESS": tmp_path / "loudness"})
    t = rows(summary)
    assert set(t) == {"LOUDNESS", "training mean"}
    assert 0 < t["LOUDNESS"]["lmd_px"] < 10 * t["training mean"]["lmd_px"]
    assert (tmp_path / "eval" / "figure3.png").is_file()  # the figures take it, its parameters fitted


@pytest.mark.parametrize("case, message", [
    ("missing", r"LATE: .*: no file for 1 of 1 test utterances .*: "),
    ("frames", r"\.npy: 3 frames of parameters, but the recording has \d+"),
    ("aam", r"\.json: made for another AAM \(aam_hash 000000000000"),
    ("undecodable", r"\.mp4: does not decode"),
    ("canvas", r"\.json: made for another AAM \(aam_hash 000000000000\).*drawn on that AAM's canvas face"),
    ("unnamed", r"\.csv: names no AAM, the corpus's is .*--format csv --corpus CORPUS"),
    ("outside", r"\.npy: landmark 0 of frame 0 at \(-50\.0, .*\) px is outside the \d+x\d+ frame"),
])
def test_bad_input_is_refused_naming_the_file_and_costs_only_itself(corpus, aam, tmp_path, case, message):
    from synthesis.trajectories import encode

    utts = corpus.ids("test")
    u = utts[0]
    gt = corpus.visual(u)
    good = folder(tmp_path, "good", {f"{u}.npy": gt})
    kind, files = {
        "missing": ("params", {"other-utt.npy": gt}),
        "frames": ("params", {f"{u}.npy": gt[:3]}),
        "aam": ("params", {f"{u}.json": json.dumps(json.loads(encode("json", gt, fps=25.0)) | {"aam_hash": "0" * 64})}),
        "undecodable": ("videos", {f"{u}.mp4": b"not a video at all"}),
        # landmarks on another AAM's canvas face, and a CSV that does not say whose canvas (written before the
        # canvas rested): re-based in silence they would carry that canvas's mouth into every frame
        "canvas": ("landmarks", {f"{u}.json": json.dumps(json.loads(encode(
            "json", gt, fps=25.0, aam=aam, landmark_names=corpus.meta["landmark_names"])) | {"aam_hash": "0" * 64})}),
        "unnamed": ("landmarks", {f"{u}.csv": "\n".join(",".join(line.split(",")[:-1]) for line in encode(
            "csv", gt, fps=25.0, aam=aam, landmark_names=corpus.meta["landmark_names"]).decode().splitlines())}),
        "outside": ("landmarks", {f"{u}.npy": np.concatenate([[corpus.landmarks(u)[0] * 0 - 50],
                                                               corpus.landmarks(u)[1: len(gt)]])}),
    }[case]
    bad = folder(tmp_path, "bad", files)
    kinds = {"params": {"GOOD": good}}
    kinds.setdefault(kind, {})["LATE"] = bad
    summary = evaluate(corpus, tmp_path, **kinds)
    assert "GOOD" in rows(summary) and "LATE" not in rows(summary)  # the others go on
    (refusal,) = summary["refused"]
    assert __import__("re").search(message, refusal), refusal


@pytest.mark.parametrize("name", ["GT", "recording", "training mean"])
def test_a_name_of_our_own_conditions_is_refused(tmp_path, name):
    with pytest.raises(OutsideError, match=f"the condition name {name!r} is taken"):
        parse_outside({"params": [f"{name}={tmp_path}"]})


def test_a_name_a_model_has_is_refused(corpus, tiny_swdnn, tmp_path):
    from synthesis.models import ModelError
    from synthesis.objective.evaluate import evaluate as run

    outside = parse_outside({"params": [f"SW-DNN={tmp_path}"]})
    with pytest.raises(ModelError, match="condition name 'SW-DNN' is taken"):
        run(corpus, [(None, str(tiny_swdnn))], tmp_path / "eval", outside=outside)
    assert not (tmp_path / "eval").exists()


def test_a_video_of_another_size_is_refused_unless_scaled(corpus, tmp_path):
    from synthesis.media import read_video_frames, write_mp4
    from synthesis.objective.evaluate import corpus_frame_size
    from synthesis.objective.outside import read_video

    u = corpus.ids("test")[0]
    frames = read_video_frames(corpus.path(u, "video.mp4"))[:, ::2, ::2]
    audio, rate = corpus.audio(u)
    path = tmp_path / f"{u}.mp4"
    write_mp4(path, frames, fps=corpus.fps, audio=audio, rate=rate)
    size = corpus_frame_size(corpus)
    with pytest.raises(OutsideError, match=r"frames of \d+x\d+ px, the corpus's are \d+x\d+: .*--scale-videos"):
        read_video(path, fps=corpus.fps, n_frames=len(frames), size=size)
    video = read_video(path, fps=corpus.fps, n_frames=len(frames), size=size, scale=True)
    assert video.frames.shape[1:3] == size and "scaled to" in video.notes[-1]
