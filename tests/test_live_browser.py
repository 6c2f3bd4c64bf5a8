"""The live page in Debian's headless Chromium with a fake microphone playing SPEECH.wav (a tiny-corpus
utterance twice, between pauses): the face, drawn by the page's WebGL, moves while the file speaks and rests
in its pauses, as read back from the page; the page shows and reports its latency. Screenshots at desktop
and phone size go to $LIVE_SCREENSHOTS_DIR when set (docs/ holds the committed ones); the measured figures
are printed (run with -s) and written to $LIVE_REPORT when set. $LIVE_CORPUS with $LIVE_MODEL run the page on
another demo-talker corpus and model (say, one trained with `--lookahead-ms 60`)."""
from __future__ import annotations

import json
import os
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from chromium import DESKTOP, FAKE_MEDIA, PHONE, browser_marks, launch, screenshot
from live_helpers import live_process

pytestmark = browser_marks()
PAUSE_S = 1.5
HOLD_MS = 1000  # how long the latency test holds back the server's answer


def speech_wav(corpus, path: Path) -> list[tuple[float, float]]:
    """SPEECH.wav: pause, utterance, pause, utterance, pause; returns the utterances' (start, end) s."""
    from synthesis.media import mono, write_wav

    x, rate = corpus.audio(corpus.ids("test")[0])
    x = mono(x)
    pause = np.zeros(int(PAUSE_S * rate), np.float32)
    write_wav(path, np.concatenate([pause, x, pause, x, pause]), rate)
    d = len(x) / rate
    return [(PAUSE_S, PAUSE_S + d), (2 * PAUSE_S + d, 2 * PAUSE_S + 2 * d)]


@pytest.fixture
def corpus_and_model(request):
    """(corpus, model): $LIVE_CORPUS and $LIVE_MODEL where set, else the tiny corpus and its SW-DNN."""
    if os.environ.get("LIVE_CORPUS"):
        return Path(os.environ["LIVE_CORPUS"]), Path(os.environ["LIVE_MODEL"])
    return request.getfixturevalue("tiny_features"), request.getfixturevalue("tiny_swdnn")


@pytest.fixture
def live_corpus(corpus_and_model):
    return corpus_and_model[0]


@pytest.fixture
def live_page(corpus_and_model):
    """`python -m synthesis live` as a user runs it, on a free loopback port."""
    with live_process(*corpus_and_model) as (base, _, _):
        yield base


def shot(page, name: str, tmp_path: Path):
    screenshot(page, name, tmp_path, prefix="live", env="LIVE_SCREENSHOTS_DIR")


def test_the_face_moves_while_the_file_speaks_and_rests_in_its_pauses(live_page, live_corpus, tmp_path):
    from playwright.sync_api import sync_playwright

    from synthesis.corpus import Corpus

    wav = tmp_path / "SPEECH.wav"
    spans = speech_wav(Corpus(live_corpus), wav)
    total = spans[-1][1] + PAUSE_S
    with sync_playwright() as p:
        browser = launch(p, *FAKE_MEDIA, f"--use-file-for-fake-audio-capture={wav}")
        page = browser.new_context(viewport=DESKTOP).new_page()
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(live_page + "/")
        page.wait_for_function("!document.getElementById('live-start').disabled", timeout=60000)
        shot(page, "ready-desktop", tmp_path)
        rest = float(page.get_attribute("#live-face", "data-rest-mouth"))
        page.click("#live-start")
        page.wait_for_function("window.liveLog.length > 0", timeout=60000)
        # Chromium's fake device loops the file: keep the first pass, from the first frame painted
        t_end = time.monotonic() + total + 1.0
        shots = 0
        while time.monotonic() < t_end:
            time.sleep(0.2)
            mouth = float(page.get_attribute("#live-face", "data-mouth") or 0)
            if shots < 1 and mouth > rest + 3:  # mid-word: the face in motion
                shot(page, "speaking-desktop", tmp_path)
                shots += 1
        log = page.evaluate("window.liveLog")
        latency_text = page.text_content("#live-latency")
        page.wait_for_timeout(1500)  # a latency report reaches the server
        stats = json.load(urllib.request.urlopen(live_page + "/stats"))

        phone = browser.new_context(viewport=PHONE, is_mobile=True, has_touch=True).new_page()
        phone.goto(live_page + "/")
        phone.wait_for_function("!document.getElementById('live-start').disabled", timeout=60000)
        phone.click("#live-start")
        phone.wait_for_function("window.liveLog.some(f => f.mouth > %f)" % (rest + 3), timeout=60000)
        shot(phone, "speaking-phone", tmp_path)
        browser.close()
    assert not errors, errors
    if os.environ.get("LIVE_REPORT"):
        Path(os.environ["LIVE_REPORT"]).with_suffix(".log.json").write_text(json.dumps(log))

    frames = np.array([f["frame"] for f in log])
    t = frames / Corpus(live_corpus).fps
    first = t < total  # the first pass through the file
    mouth = np.array([f["mouth"] for f in log])[first]
    level = np.array([f["level_db"] for f in log])[first]
    latency = np.array([f["latency_ms"] for f in log])[first]
    t = t[first]
    # painted all along; how many of the 30 a second depends on the machine (SwiftShader draws in software)
    assert len(t) > 2 * total and np.diff(t).max() < 1.0
    # Where the file is silent (the pauses, away from the words' look-ahead and coarticulation) the face rests;
    # while it speaks, it moves. The audio level the page captured tells which is which.
    quiet = level < -70
    far = np.array([not any(a - 0.5 < tt < b + 0.5 for a, b in spans) for tt in t])
    in_words = np.array([any(a + 0.1 < tt < b - 0.1 for a, b in spans) for tt in t])
    assert quiet[far].mean() > 0.9 and (level[in_words] > -50).mean() > 0.5  # the page heard the file
    still = mouth[far & quiet]
    moving = mouth[in_words]
    lookahead = stats["lookahead_ms"]
    report = {"frames_painted": int(len(t)), "mouth_rest_px": float(np.median(still)),
              "mouth_pause_range_px": float(np.ptp(still)), "mouth_speech_range_px": float(np.ptp(moving)),
              "latency_ms_p50": float(np.percentile(latency, 50)), "latency_ms_p95": float(np.percentile(latency, 95)),
              "lookahead_ms": lookahead, "page_latency_text": latency_text, "stats": stats}
    print(json.dumps(report, indent=1))
    if os.environ.get("LIVE_REPORT"):
        Path(os.environ["LIVE_REPORT"]).write_text(json.dumps(report, indent=1))
    assert len(still) > 8 and len(moving) > 8
    assert np.ptp(still) < 0.5  # at rest: the same face, frame after frame
    assert np.ptp(moving) > 4 and np.std(moving) > 5 * max(np.std(still), 0.05)
    assert latency_text.strip().isdigit()
    assert stats["latency_reports"] > 0 and stats["frames"] >= len(log)
    assert np.all(latency > lookahead - 40)  # no frame can come before its look-ahead (less one chunk's stamp)


def test_the_page_draws_the_face_as_the_aam_renders_it_and_animates_a_file_in_time(live_page, live_corpus,
                                                                                   tmp_path):
    import base64

    import cv2
    from playwright.sync_api import sync_playwright

    from synthesis.corpus import Corpus
    from synthesis.features.aam import AAM, psnr
    from synthesis.media import frame_count, read_audio

    corpus = Corpus(live_corpus)
    aam = AAM.load(corpus.aam_path)
    d = aam.drawing_model()
    visual = corpus.visual(corpus.ids("test")[0])
    wav = tmp_path / "SPEECH.wav"
    speech_wav(corpus, wav)
    with sync_playwright() as p:
        browser = launch(p, *FAKE_MEDIA)
        page = browser.new_context(viewport=DESKTOP).new_page()
        page.goto(live_page + "/")
        page.wait_for_function("window.liveFace !== undefined", timeout=60000)
        scores = []
        for k in (0, len(visual) // 2, int(np.argmax(visual[:, 0]))):
            page.evaluate("y => window.liveFace.draw(y)", visual[k].tolist())
            url = page.evaluate("document.getElementById('live-face').toDataURL('image/png')")
            png = np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8)
            drawn = cv2.cvtColor(cv2.imdecode(png, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
            mesh = d["mesh_origin"] + np.tensordot(visual[k], d["mesh_basis"], axes=1)  # at the mean pose
            placed = aam.place(mesh[None, : aam.n_landmarks_], aam.canvas_landmarks_[None])[0]
            rendered = aam.render(visual[k])  # over the canvas frame, as `render` draws it
            scores.append(psnr(drawn, rendered, aam.mesh_mask(placed)))
        # file mode: choose the file, play it, and the face shows the frame of the sound being heard
        page.set_input_files("#file-input", str(wav))
        page.wait_for_selector("#file-downloads:not([hidden])", timeout=120000)
        frames = int(page.get_attribute("#live-face", "data-file-frames"))
        page.evaluate("document.getElementById('file-audio').play()")
        page.wait_for_function("document.getElementById('file-audio').currentTime > 0.5", timeout=30000)
        lags, shown = [], []
        for _ in range(20):
            t, k = page.evaluate("""(() => [document.getElementById('file-audio').currentTime,
                                            +document.getElementById('live-face').dataset.frame])()""")
            lags.append(int(np.floor(t * 30)) - k)
            shown.append(k)
            page.wait_for_timeout(150)
        shot(page, "file-desktop", tmp_path)
        browser.close()
    print(f"WebGL face vs the AAM's render: PSNR {', '.join(f'{s:.1f}' for s in scores)} dB; file-mode lag (frames): {lags}")
    assert min(scores) > 30  # inside the mesh, the same face: 8-bit basis, half-resolution motion, feathering aside
    assert frames == frame_count(len(read_audio(wav)[0]) / read_audio(wav)[1], 30)
    # never ahead of the sound, following it (behind by the time since the last paint: software WebGL on a
    # loaded machine paints a few times a second, an idle one every refresh)
    assert min(lags) >= 0 and np.median(lags) <= 10
    assert np.all(np.diff(shown) >= 0) and shown[-1] - shown[0] > 30


def test_the_latency_counts_from_the_streams_first_sample_however_late_the_server_answers(live_page, live_corpus,
                                                                                         tmp_path):
    """The microphone runs before the server's "ready"; what it captured then is not sent, so the stream
    (and its frame k, the sound at k / fps) starts with the first chunk sent. Here the server's answer is
    held back a second: a page that counted from its first captured sample would add that second to every
    frame's latency. A loaded machine can fall behind the stream and add a growing backlog to the later
    frames, so the test reads the least share, which a miscounted start puts at a second or more."""
    from playwright.sync_api import sync_playwright

    from synthesis.corpus import Corpus

    wav = tmp_path / "SPEECH.wav"
    speech_wav(Corpus(live_corpus), wav)
    held = {}

    def route(ws):
        held["page"] = ws
        ws.on_message(lambda m: held.setdefault("early", []).append(m))  # the start message waits here

    with sync_playwright() as p:
        browser = launch(p, *FAKE_MEDIA, f"--use-file-for-fake-audio-capture={wav}")
        page = browser.new_context(viewport=DESKTOP).new_page()
        page.route_web_socket("**/ws", route)
        page.goto(live_page + "/")
        page.wait_for_function("!document.getElementById('live-start').disabled", timeout=60000)
        page.click("#live-start")
        page.wait_for_timeout(HOLD_MS)  # the microphone runs; nothing is sent before "ready"
        ws = held["page"]
        assert held.get("early") and page.evaluate("window.liveLog.length") == 0
        server = ws.connect_to_server()
        server.on_message(lambda m: ws.send(m))
        ws.on_message(lambda m: server.send(m))
        for m in held.get("early", []):
            server.send(m)
        page.wait_for_function("window.liveLog.length > 60", timeout=60000)
        log = page.evaluate("window.liveLog")
        lookahead = float(page.evaluate("window.liveFace && document.getElementById('lookahead').textContent"))
        browser.close()
    latency = np.array([f["latency_ms"] for f in log])
    share = latency - lookahead
    print(f"held back {HOLD_MS} ms: the page's share least {share.min():.1f} ms, p50 {np.median(share):.1f} ms, "
          f"p95 {np.percentile(share, 95):.1f} ms")
    # soon after its sound (a frame may need a little less sound than the model's figure, its most)
    assert -20 < share.min() < HOLD_MS / 2
