"""``bundle --params / --landmarks / --clips`` on the tiny corpus: other systems' output becomes conditions of
the study like any model's, its clips checked (one per sentence, the sentence's duration and sound, the
sync check) and re-encoded only where needed; any problem refuses the bundle, naming the file, with nothing
written."""
from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from synthesis.judge import Judge
from synthesis.objective.outside import parse_outside

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def corpus(tiny_features):
    from synthesis.corpus import Corpus

    return Corpus(tiny_features)


def system(tmp_path, corpus, kind: str, *, fps=None, other_sound=False):
    """A folder of one file per test utterance: GT's parameters, the tracked points, or the recording."""
    from synthesis.media import read_video_frames, write_mp4

    d = tmp_path / kind
    d.mkdir(parents=True, exist_ok=True)
    for u in corpus.ids("test"):
        if kind == "params":
            np.save(d / f"{u}.npy", corpus.visual(u))
        elif kind == "landmarks":
            np.save(d / f"{u}.npy", corpus.landmarks(u)[: len(corpus.visual(u))])
        else:
            frames = read_video_frames(corpus.path(u, "video.mp4"))
            audio, rate = corpus.audio(u)
            if other_sound:  # another sentence's sound, repeated to this one's length
                audio = np.resize(corpus.audio(corpus.ids("train")[0])[0], audio.shape)
            if fps:  # every frame twice: the same clip at twice the rate
                frames = np.repeat(frames, 2, axis=0)
            write_mp4(d / f"{u}.mp4", frames, fps=fps or corpus.fps, audio=audio, rate=rate)
    return d


@pytest.mark.django_db
def test_outside_conditions_become_conditions_of_the_study(corpus, tmp_path, settings):
    from evaluation.study.services import study_import_bundle
    from synthesis.bundle import make_bundle

    outside = parse_outside({"params": [f"COPY={system(tmp_path, corpus, 'params')}"],
                             "landmarks": [f"POINTS={system(tmp_path, corpus, 'landmarks')}"],
                             "clips": [f"CLIP={system(tmp_path, corpus, 'clips')}",
                                       f"CLIP50={system(tmp_path / 'x', corpus, 'clips', fps=50)}"]})
    manifest = make_bundle(corpus, [], tmp_path / "set.zip", sentences=1, workers=1, outside=outside)
    assert manifest["conditions"] == ["GT", "COPY", "POINTS", "CLIP", "CLIP50"]
    u = corpus.ids("test")[0]
    with zipfile.ZipFile(tmp_path / "set.zip") as z:
        assert json.loads(z.read("manifest.json")) == manifest
        # a clip already in the study's encoding is taken byte for byte; one at 50 fps is re-encoded at 30
        assert z.read("clips/test-001-CLIP.mp4") == (tmp_path / "clips" / f"{u}.mp4").read_bytes()
        assert z.read("clips/test-001-CLIP50.mp4") != (tmp_path / "x" / "clips" / f"{u}.mp4").read_bytes()
    sync = (tmp_path / "set.sync.csv").read_text()
    assert all(f"test-001,{c}," in sync for c in ("COPY", "POINTS", "CLIP", "CLIP50"))
    settings.MEDIA_ROOT = tmp_path / "media"
    assert study_import_bundle(slug="own", zip_path=tmp_path / "set.zip").conditions == manifest["conditions"]


@pytest.mark.parametrize("case, message", [
    ("missing", r"MINE: .*: no file for 1 of 1 test utterances"),
    ("sound", r"\.mp4: its sound is not utt\d+'s \(envelope correlation"),
    ("name", r"the condition name 'GT' is taken"),
])
def test_a_bad_outside_condition_refuses_the_bundle_naming_the_file(corpus, tmp_path, case, message):
    from synthesis.bundle import BundleRefused, make_bundle
    from synthesis.objective.outside import OutsideError

    with pytest.raises((BundleRefused, OutsideError), match=message):
        if case == "missing":
            (tmp_path / "empty").mkdir()
            outside = parse_outside({"params": [f"MINE={tmp_path / 'empty'}"]})
        elif case == "sound":
            outside = parse_outside({"clips": [f"MINE={system(tmp_path, corpus, 'clips', other_sound=True)}"]})
        else:
            outside = parse_outside({"params": [f"GT={tmp_path}"]})
        make_bundle(corpus, [], tmp_path / "set.zip", sentences=1, workers=1, outside=outside)
    assert not (tmp_path / "set.zip").exists() and not (tmp_path / "set.sync.csv").exists()


class FakeJudge(Judge):
    """A judge that reads each clip's offset from its file name: COPY's clips 300 ms late, the rest in sync."""

    def offset_video(self, path):
        from synthesis.judge import SyncScore

        late = 300.0 if "COPY" in str(path) else 500.0 if "catch" in str(path) else 0.0
        return SyncScore(late, 0.5, 0.2)


def test_with_a_judge_its_verdict_decides_and_catch_clips_are_timed_not_refused(corpus, tmp_path):
    import csv

    from synthesis.bundle import BundleRefused, make_bundle

    outside = parse_outside({"params": [f"COPY={system(tmp_path, corpus, 'params')}"]})
    with pytest.raises(BundleRefused, match=r"1 clip\(s\) beyond .* by the sync judge\): clips/test-001-COPY.mp4 "
                                            r"\(\+300 ms, sound late\)"):
        make_bundle(corpus, [], tmp_path / "set.zip", sentences=1, workers=1, outside=outside, catch=1,
                    judge=FakeJudge())
    assert not (tmp_path / "set.zip").exists()
    rows = {r["clip"]: r for r in csv.DictReader(open(tmp_path / "set.sync.csv"))}
    assert rows["clips/catch-01.mp4"]["judge_offset_ms"] == "500.0"  # timed and reported, not refused
    assert rows["clips/test-001-GT.mp4"]["verdict"] == "ok" and rows["clips/test-001-GT.mp4"]["lse_c"] == "0.500"
