"""Real video in, a study bundle out: four GRID s1 clips through import, features, a tiny model and a bundle.

The clips are the fixture's (tests/fixtures/grid, CC BY 4.0, Cooke et al. 2006): three with GRID's own
``.align``, one (lbad8p) with no transcript, whose name gives the sentence.
"""
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from chromium import requires_chromium

pytestmark = pytest.mark.slow

GRID = Path(__file__).parent / "fixtures" / "grid"
S1 = ("bbaf2n", "pbac2p", "sbaa4n", "lbad8p")


@pytest.fixture(scope="module")
def grid_corpus(tmp_path_factory):
    from synthesis.corpus.importer.build import import_corpus

    src = tmp_path_factory.mktemp("grid_src")
    for f in GRID.iterdir():
        if f.stem in S1:
            shutil.copy(f, src / f.name)
    out = tmp_path_factory.mktemp("grid") / "grid_corpus"
    summary = import_corpus(src, out, workers=2, progress=False)
    assert summary["refused"] == [] and summary["imported"] == 4
    return out


def test_the_imported_corpus_passes_the_checker_with_the_recordings_pixels(grid_corpus):
    from synthesis.corpus import Corpus
    from synthesis.corpus.check import check_corpus
    from synthesis.media import probe_mp4

    problems, summary = check_corpus(grid_corpus)
    assert problems == [] and summary.utterances == 4
    corpus = Corpus(grid_corpus)
    assert corpus.meta["fps"] == 25 and corpus.frame_rate == 25 and corpus.audio_rate == 44100
    assert {len(corpus.ids(s)) for s in ("val", "test")} == {1}
    info = probe_mp4(corpus.path("bbaf2n", "video.mp4"))
    assert (info.width, info.height, info.video_codec, info.audio_codec) == (360, 288, "h264", "aac")
    build = corpus.meta["build"]
    assert build["talker"] == "imported recordings" and Path(build["source"]).name.startswith("grid_src")
    assert {"pocketsphinx", "dlib-bin", "face-recognition-models", "av"} <= set(build["tools"])


def test_words_are_the_transcripts_and_a_grid_name_gives_the_sentence(grid_corpus):
    from synthesis.corpus import Corpus, read_lab

    corpus = Corpus(grid_corpus)
    words = lambda u: [w.label for w in read_lab(corpus.path(u, "words.lab")) if w.label not in ("sil", "sp")]
    assert words("bbaf2n") == ["bin", "blue", "at", "f", "two", "now"]
    assert words("lbad8p") == ["lay", "blue", "at", "d", "eight", "please"]
    assert corpus.text("lbad8p") == "lay blue at d eight please"
    phones = corpus.phones("bbaf2n")
    assert phones[0].label == "sil" and phones[-1].label == "sil"
    assert [p.label for p in phones if p.label not in ("sil", "sp")][:3] == ["b", "ih", "n"]


def test_the_import_report_gives_the_sentence_ends_apart(grid_corpus, capsys):
    """Against GRID's own alignments of bbaf2n, pbac2p and sbaa4n, from the words alone."""
    import argparse

    from synthesis.corpus.importer.report import cmd_report

    cmd_report(argparse.Namespace(corpus=str(grid_corpus), reference=str(GRID), figures=None))
    out = capsys.readouterr().out
    assert "word boundaries against" in out and "(3 utterances)" in out
    rows = {line.split("  ")[1].strip(): line for line in out.splitlines() if "boundaries: median" in line}
    assert set(rows) == {"all", "inside the sentence", "at its two ends", "first word's start", "last word's end"}
    assert " 3 boundaries" in rows["first word's start"] and " 3 boundaries" in rows["last word's end"]
    median = lambda row: float(row.split("median ")[1].split(" ms")[0])
    assert median(rows["at its two ends"]) <= 40 and median(rows["all"]) <= 20


def test_the_landmarks_sit_on_the_mouth_below_a_pixel(grid_corpus):
    from synthesis.corpus import Corpus

    corpus = Corpus(grid_corpus)
    names = corpus.meta["landmark_names"]
    lm = corpus.landmarks("bbaf2n")
    assert lm.shape == (74, 34, 2) and lm.dtype == np.float32
    left, right = lm[:, names.index("outer_lip_left_corner")], lm[:, names.index("outer_lip_right_corner")]
    width = right[:, 0] - left[:, 0]
    assert 30 < np.median(width) < 60  # GRID's mouth: about 40 px wide at 360 x 288
    assert (lm[:, names.index("subnasale"), 1] < lm[:, names.index("outer_lip_upper_2"), 1]).all()
    assert (lm[:, names.index("jaw_05"), 1] > lm[:, names.index("outer_lip_lower_2"), 1]).all()
    assert np.mean(np.abs(lm - np.round(lm)) > 0.01) > 0.5  # not whole pixels


@pytest.fixture(scope="module")
def grid_model(grid_corpus, tmp_path_factory):
    """(a copy of the import with its features, a 2-epoch SW-DNN's file)."""
    from swdnn.network import SWDNNConfig
    from swdnn.train import TrainConfig
    from synthesis.corpus import Corpus
    from synthesis.features.extract import extract_features
    from synthesis.models.swdnn import SWDNNModel

    root = tmp_path_factory.mktemp("grid_features") / "grid"
    shutil.copytree(grid_corpus, root)
    extract_features(root, workers=1, progress=False)
    model = SWDNNModel(SWDNNConfig(hidden=32, layers=1), TrainConfig(epochs=2, batch_size=32)).fit(Corpus(root))
    model.save(root.parent / "swdnn.pt")
    return root, root.parent / "swdnn.pt"


def test_the_canvas_face_of_a_real_talker_rests_as_its_references_do(grid_model):
    from test_face_at_rest import TOLERANCE, canvas_against_references

    canvas, references = canvas_against_references(grid_model[0])
    assert abs(canvas - references) <= TOLERANCE, (canvas, references)


def test_features_a_tiny_model_and_a_bundle_work_on_the_import(grid_model, tmp_path):
    from synthesis.bundle import make_bundle
    from synthesis.corpus import Corpus

    root, model = grid_model
    corpus = Corpus(root)
    for u in corpus.ids():
        assert len(corpus.visual(u)) == len(corpus.landmarks(u))
    # a 2-epoch network's mouth hardly moves but where it eases to rest around the speech, which the sync
    # check times as a lag of its own: the parts are what is tested, so its verdict is overruled
    manifest = make_bundle(corpus, [("SW-DNN", str(model))], tmp_path / "grid.zip",
                           sentences=1, workers=1, catch=2, kinds=("shifted", "recording"), allow_offsets=True)
    assert manifest["conditions"] == ["GT", "SW-DNN"] and len(manifest["sentences"]) == 1
    # asked for, a recorded corpus's catch trials: the sound shifted (answer "Synthesised") and the raw recording ("Real")
    assert [c["answer"] for c in manifest["catch_trials"]] == ["Synthesised", "Real"]
    with zipfile.ZipFile(tmp_path / "grid.zip") as z:
        assert sorted(n for n in z.namelist() if n.endswith(".mp4")) == sorted(
            [*manifest["sentences"][0]["clips"].values(), "clips/catch-01.mp4", "clips/catch-02.mp4"])
        z.extract("clips/catch-02.mp4", tmp_path)
    _the_real_catch_clip_is_the_recording(corpus, tmp_path / "clips" / "catch-02.mp4")


def _the_real_catch_clip_is_the_recording(corpus, clip):
    """Its pictures are the recording's (re-encoded with every clip's settings), and sound and picture
    start together as the site's import requires."""
    from synthesis.bundle import choose_sentences
    from synthesis.features.aam import psnr
    from synthesis.media import probe_mp4, read_video_frames

    (utt,) = choose_sentences(corpus, 1, seed=0)  # the bundle's one sentence, whose recording it is
    recorded = read_video_frames(corpus.path(utt, "video.mp4"))
    info = probe_mp4(clip)
    assert info.frames == len(recorded) and abs(info.audio_start_s - info.video_start_s) < 1 / corpus.fps
    frames = read_video_frames(clip)
    assert min(psnr(a, b) for a, b in zip(frames, recorded)) > 30


def test_a_recording_given_as_another_systems_video_is_tracked_within_the_trackers_noise(grid_corpus, tmp_path):
    """``evaluate --videos``: the corpus's own videos, tracked again by the importer's tracker, land where
    the import put them, so an outside system's lmd_px is the distance of its lips alone."""
    from synthesis.corpus import Corpus
    from synthesis.objective.evaluate import corpus_frame_size
    from synthesis.objective.outside import track_videos

    corpus = Corpus(grid_corpus)
    files = {u: corpus.path(u, "video.mp4") for u in corpus.ids()}
    frames = {u: len(corpus.landmarks(u)) for u in corpus.ids()}
    tracked = track_videos(files, fps=corpus.fps, frames=frames, size=corpus_frame_size(corpus), workers=2)
    for u in corpus.ids():
        assert np.linalg.norm(tracked[u] - corpus.landmarks(u), axis=-1).mean() < 0.5


@pytest.mark.browser
@requires_chromium()
def test_the_live_page_rests_on_the_talkers_own_frames_with_their_blinks(grid_model, tmp_path):
    """The live page on a real talker: the recording's aspect ratio, and the mouth drawn over a loop of a
    training sentence's frames at rest (eyes open where it turns), each at its head pose onto that
    sentence's reference, as ``render`` draws over recorded frames; outside the mouth, the frame itself."""
    import base64

    import cv2
    from playwright.sync_api import sync_playwright

    from chromium import DESKTOP, PHONE, launch, screenshot
    from live_helpers import live_process
    from synthesis.corpus import Corpus
    from synthesis.features.aam import AAM, Reference, psnr
    from synthesis.live.loop import OPEN, blink_count
    from synthesis.media import read_video_frames

    root, model = grid_model
    corpus = Corpus(root)
    aam = AAM.load(corpus.aam_path)
    with live_process(root, model) as (base, banner, face):
        loop = face["loop"]
        assert loop["utt"] in corpus.ids("train") and loop["about"] in banner
        ratio = np.array(loop["eye_ratio"])
        frames = len(loop["poses"])
        assert frames >= 0.8 * corpus.fps and len(ratio) == frames
        assert ratio[0] >= OPEN * loop["open_eye"] and ratio[-1] >= OPEN * loop["open_eye"]  # it turns on open eyes
        blink = int(np.argmin(ratio))  # the most closed eyes in it (these four clips' rests hold no blink)
        assert loop["blinks"] == blink_count(ratio)
        recorded = corpus.landmarks(loop["utt"])[loop["start"]: loop["start"] + frames]
        video = read_video_frames(corpus.path(loop["utt"], "video.mp4"))
        reference = Reference.load(corpus.path(loop["utt"], "reference.npz"))
        y = corpus.visual(loop["utt"])[loop["start"] + blink]
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_context(viewport=DESKTOP).new_page()
            page.goto(base + "/")
            page.wait_for_function("window.liveFace !== undefined", timeout=60000)
            box = page.locator("#live-face").bounding_box()
            assert box["width"] / box["height"] == pytest.approx(360 / 288, rel=0.01)  # not squeezed
            seen = set()
            for _ in range(30):  # the face is alive: the loop plays while nobody speaks
                seen.add(int(page.get_attribute("#live-face", "data-loop-frame")))
                page.wait_for_timeout(50)
            assert len(seen) >= 5
            scores = []
            for k in sorted({0, blink, frames // 2, frames - 1}):
                url = page.evaluate("""([y, k]) => { window.liveFace.draw(y, k);  // one task: no repaint between
                                          return document.getElementById('live-face').toDataURL('image/png'); }""",
                                    [y.tolist(), k])
                png = np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8)
                drawn = cv2.cvtColor(cv2.imdecode(png, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
                frame = video[loop["start"] + k]
                rendered = next(aam.render_many(y[None], frames=[frame], landmarks=recorded[k: k + 1],
                                                reference=reference))
                placed = aam.placed(y[None], recorded[k: k + 1], reference)[0]
                mesh = aam.mesh_mask(placed)
                scores.append((psnr(drawn, rendered, mesh), psnr(drawn, frame, ~mesh)))
            screenshot(page, "grid-fixture-desktop", tmp_path, prefix="live", env="LIVE_SCREENSHOTS_DIR")
            phone = browser.new_context(viewport=PHONE, is_mobile=True, has_touch=True).new_page()
            phone.goto(base + "/")
            phone.wait_for_function("window.liveFace !== undefined", timeout=60000)
            box = phone.locator("#live-face").bounding_box()
            assert box["width"] / box["height"] == pytest.approx(360 / 288, rel=0.01) and box["width"] <= PHONE["width"]
            browser.close()
    print(f"rest loop: {loop['about']}; frames 0, {blink} (eyes most closed), middle and last: PSNR inside the mesh vs render, outside vs the recorded frame: {scores}")
    for inside, outside in scores:  # the mouth is the model's, drawn as render draws it; the rest is the frame
        assert inside > 30 and outside > 30


def test_a_blink_is_two_frames_or_more_of_closing_eyes():
    from synthesis.live.loop import blink_count

    open_eyes = np.full(30, 0.32)
    assert blink_count(open_eyes) == 0
    one = open_eyes.copy()
    one[10] = 0.1  # one frame: the tracker's slip, not a blink
    assert blink_count(one) == 0
    two = open_eyes.copy()
    two[10:13] = [0.18, 0.15, 0.2]
    two[25:27] = 0.19
    assert blink_count(two) == 2


def test_an_unreadable_recording_costs_the_rest_loop_only_itself(grid_model, tmp_path):
    from synthesis.corpus import Corpus
    from synthesis.features.aam import AAM
    from synthesis.live.loop import rest_loop

    root = tmp_path / "grid"
    shutil.copytree(grid_model[0], root)
    corpus = Corpus(root)
    aam = AAM.load(corpus.aam_path)
    first = rest_loop(corpus, aam)
    corpus.path(first.utt, "video.mp4").write_bytes(b"not a video")
    second = rest_loop(corpus, aam)
    assert second.utt and second.utt != first.utt and second.reference is not None
    for utt in corpus.ids("train"):
        corpus.path(utt, "video.mp4").write_bytes(b"not a video")
    last = rest_loop(corpus, aam)  # nothing left to loop: the canvas frame, and why
    assert last.utt == "" and "could be read" in last.describe() and "video.mp4" in last.describe()
