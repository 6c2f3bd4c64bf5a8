"""Rendering AAM parameters to browser-playable video: the file, its timing, its errors, Chromium playing it."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from chromium import launch, requires_chromium
from synthesis.features.aam import AAM, psnr
from synthesis.cli import main
from synthesis.corpus import Corpus
from synthesis.media import probe_mp4, read_video_frames, write_wav
from synthesis.render import RenderError, render_clip



@pytest.fixture(scope="module")
def gt_clip(tiny_features, tmp_path_factory):
    """The ground-truth clip of the tiny corpus's test sentence, rendered from its visual.npy."""
    c = Corpus(tiny_features)
    utt = c.ids("test")[0]
    aam = AAM.load(c.aam_path)
    audio, rate = c.audio(utt)
    out = tmp_path_factory.mktemp("render") / f"{utt}-GT.mp4"
    n = render_clip(aam, c.visual(utt), audio, rate, out, fps=c.fps)
    return out, aam, c.visual(utt), len(audio) / rate, n


def test_the_clip_is_h264_yuv420p_with_aac_and_every_frame(gt_clip):
    path, aam, visual, duration, n = gt_clip
    info = probe_mp4(path)
    assert n == len(visual) == info.frames
    assert (info.video_codec, info.pix_fmt, info.audio_codec) == ("h264", "yuv420p", "aac")
    assert (info.height, info.width) == aam.frame_size and info.fps == 30
    assert abs(info.video_start_s - info.audio_start_s) <= 1 / 30  # decoded offset within one frame
    assert abs(info.duration_s - duration) <= 2 / 30


def test_the_decoded_frames_are_the_rendered_ones(gt_clip):
    path, aam, visual, _, _ = gt_clip
    decoded = read_video_frames(path)
    for k in (0, len(visual) // 2, len(visual) - 1):
        assert psnr(decoded[k], aam.render(visual[k])) > 35  # only H.264 (crf 18) and yuv420p losses


def test_parameters_that_do_not_fit_the_aam_are_refused(tiny_features, tmp_path, capsys):
    c = Corpus(tiny_features)
    utt = c.ids("test")[0]
    aam = AAM.load(c.aam_path)
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((len(c.visual(utt)), aam.n_params + 3), np.float32))
    out = tmp_path / "clip.mp4"
    code = main(["render", str(tiny_features), str(bad), "--audio", str(c.path(utt, "audio.wav")), "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert f"shape ({len(c.visual(utt))}, {aam.n_params + 3}) does not fit the AAM ({aam.n_params} parameters)" in err
    assert not out.exists() and not list(tmp_path.glob(".clip.mp4*"))
    with pytest.raises(RenderError, match="NaN"):
        render_clip(aam, np.full((5, aam.n_params), np.nan), None, None, out, fps=30)


def test_audio_of_another_length_is_refused(tiny_features, tmp_path):
    c = Corpus(tiny_features)
    utt = c.ids("test")[0]
    aam = AAM.load(c.aam_path)
    audio, rate = c.audio(utt)
    with pytest.raises(RenderError, match=r"frames, but the audio \(.* s at 30 fps\) needs"):
        render_clip(aam, c.visual(utt), audio[: len(audio) // 2], rate, tmp_path / "x.mp4", fps=30)
    assert not (tmp_path / "x.mp4").exists()


def test_the_render_command_writes_the_clip(tiny_features, tmp_path):
    c = Corpus(tiny_features)
    utt = c.ids("val")[0]
    audio, rate = c.audio(utt)
    wav = tmp_path / "stereo.wav"
    write_wav(wav, np.stack([audio, audio], axis=1), rate)  # any audio file the reader knows
    out = tmp_path / "clip.mp4"
    assert main(["render", str(tiny_features), str(c.path(utt, "visual.npy")), "--audio", str(wav), "--out", str(out)]) == 0
    assert probe_mp4(out).frames == len(c.visual(utt))


def test_clips_over_a_recorded_sentence_differ_only_in_the_lower_face(tiny_features, tmp_path):
    import cv2

    from synthesis.features.aam import _apply, _invert

    c = Corpus(tiny_features)
    utt, other = c.ids("test")[0], c.ids("train")[0]
    aam = AAM.load(c.aam_path)
    gt = c.visual(utt)
    mouth = c.visual(other)[np.minimum(np.arange(len(gt)), len(c.visual(other)) - 1)]  # another sentence's lower face
    np.save(tmp_path / "other.npy", mouth)
    clips = {}
    for name, params in (("GT", c.path(utt, "visual.npy")), ("other", tmp_path / "other.npy")):
        clips[name] = tmp_path / f"{name}.mp4"
        assert main(["render", str(tiny_features), str(params), "--audio", str(c.path(utt, "audio.wav")),
                     "--out", str(clips[name]), "--over", utt]) == 0
    recorded, lms = read_video_frames(c.path(utt, "video.mp4")), c.landmarks(utt)
    a, b = read_video_frames(clips["GT"]), read_video_frames(clips["other"])
    differs = 0
    for k in range(0, len(gt), 7):
        meshes = np.zeros(aam.frame_size, bool)
        for y in (gt[k], mouth[k]):  # both clips' lower faces, placed at the recorded frame's head pose
            placed = _apply(aam.shape(y).astype(np.float64), _invert(aam.align(lms[k])))
            meshes |= aam.mesh_mask(placed)
        around = ~cv2.dilate(meshes.view(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        assert psnr(a[k], recorded[k], around) > 35 and psnr(b[k], recorded[k], around) > 35  # the recording
        assert psnr(a[k], recorded[k], meshes) > 28  # GT is the recorded face, through the AAM
        differs += psnr(a[k], b[k], meshes) < psnr(a[k], recorded[k], meshes)
    assert differs >= 3  # where the sentences' mouths differ, so do the clips
    code = main(["render", str(tiny_features), str(c.path(utt, "visual.npy")), "--audio", str(c.path(utt, "audio.wav")),
                 "--out", str(tmp_path / "x.mp4"), "--over", "no-such-utt"])
    assert code == 2 and not (tmp_path / "x.mp4").exists()


@pytest.mark.browser
@requires_chromium()
def test_a_rendered_clip_plays_to_its_end_in_chromium(gt_clip, tmp_path):
    from playwright.sync_api import sync_playwright

    path, _, visual, duration, _ = gt_clip
    page_file = Path(path).with_suffix(".html")
    page_file.write_text(f'<!doctype html><video id="v" muted playsinline src="{Path(path).name}"></video>')
    with sync_playwright() as p:
        browser = launch(p, "--allow-file-access-from-files")
        try:
            page = browser.new_page()
            page.goto(page_file.as_uri())
            result = page.evaluate("""() => new Promise((resolve) => {
                const v = document.getElementById('v');
                v.addEventListener('ended', () => resolve({ended: true, t: v.currentTime, w: v.videoWidth,
                                                           h: v.videoHeight, d: v.duration}));
                v.addEventListener('error', () => resolve({ended: false, error: v.error && v.error.code}));
                v.play().catch((e) => resolve({ended: false, error: String(e)}));
            })""")
        finally:
            browser.close()
    assert result.get("ended"), result
    assert (result["h"], result["w"]) == (256, 256)
    assert abs(result["d"] - duration) <= 2 / 30


@pytest.mark.slow
def test_bench_render_times_the_render_command_and_clips_over_recorded_frames(tiny_features):
    from synthesis.bench.render import bench
    from synthesis.corpus import Corpus

    r = bench(Corpus(tiny_features), frames=90, sentences=1)
    assert r["frames"] == 90 and r["render_fps"] > 0 and r["render_s"] > 0
    assert r["over_recorded_frames"] == len(Corpus(tiny_features).visual(Corpus(tiny_features).ids("test")[0]))


def test_a_damaged_reference_is_refused_naming_the_file_and_what_to_do(tiny_features, tmp_path):
    import shutil

    from synthesis.corpus import Corpus
    from synthesis.features.aam import AAMError
    from synthesis.render import recorded_frames

    root = tmp_path / "c"
    shutil.copytree(tiny_features, root)
    corpus = Corpus(root)
    utt = corpus.ids("test")[0]
    corpus.path(utt, "reference.npz").write_bytes(b"not a reference")
    with pytest.raises(AAMError, match=rf"{utt}/reference.npz: not a sentence reference .* features CORPUS --force"):
        recorded_frames(corpus, utt)
