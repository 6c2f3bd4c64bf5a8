"""The live server's sessions: each its own stream, batched through one network, and no misbehaving client
(too fast, garbage, oversized, gone mid-word, one too many) ever harms another session or the server."""
from __future__ import annotations

import asyncio
import json

import numpy as np
import pytest

from live_helpers import CHUNK, RATE, good_client, running, speech, stats

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def live(tiny_features, tiny_swdnn):
    from synthesis.corpus import Corpus
    from synthesis.models import load_model

    corpus = Corpus(tiny_features)
    return {"corpus": corpus, "path": tiny_swdnn, "model": load_model(tiny_swdnn), "audio": speech(corpus)}


def make_server(live, **limits):
    from synthesis.live.server import load_server
    from synthesis.live.session import Limits

    return load_server(live["corpus"].root, live["path"], limits=Limits(**limits))


def offline(live, audio: np.ndarray) -> np.ndarray:
    return live["model"].predict(audio.astype(np.float32) / 32768, RATE)


async def bad_client(base, bad):
    import aiohttp

    async with aiohttp.ClientSession() as http:
        async with http.ws_connect(base.replace("http", "ws") + "/ws", max_msg_size=0) as ws:
            return await bad(ws)


def run_with_good_session(live, server, bad):
    """(the bad client's close, the good session's frames, a later session's frames, /stats after)."""
    audio = live["audio"][: int(2.0 * RATE)]

    async def scenario():
        async with running(server) as base:
            good = asyncio.ensure_future(good_client(base, audio))
            await asyncio.sleep(0.3)  # the good session is streaming when the bad one starts
            closed = await bad_client(base, bad)
            got = await good
            later = await good_client(base, audio[: int(0.8 * RATE)])
            await asyncio.sleep(0.2)
            return closed, got, later, await stats(base)

    closed, got, later, after = asyncio.run(scenario())
    expected = offline(live, audio)
    n = len(got["frames"])
    assert n >= len(expected) - 8  # all but the frames past the end of the streamed audio
    assert np.abs(got["frames"] - expected[:n]).max() < 1e-3  # its own stream, undisturbed
    assert len(later["frames"]) > 10
    assert after["sessions"] == 0
    return closed, after


async def _start(ws):
    await ws.send_json({"type": "start", "rate": RATE})
    msg = await ws.receive(timeout=60)
    assert json.loads(msg.data)["type"] == "ready"


async def _receive_close(ws) -> tuple[int, str]:
    """Read until the server's close frame; its code and reason."""
    import aiohttp

    while True:
        msg = await ws.receive(timeout=30)
        if msg.type == aiohttp.WSMsgType.CLOSE:
            return int(msg.data), str(msg.extra)
        if msg.type in (aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.ERROR):
            return ws.close_code, ""


def test_a_client_sending_faster_than_real_time_is_closed_and_the_others_are_served(live):
    async def too_fast(ws):
        await _start(ws)
        for i in range(0, 3 * RATE, 8000):  # 3 s of audio at once, in half-second messages
            await ws.send_bytes(live["audio"][i:i + 8000].tobytes())
        return await _receive_close(ws)

    (code, reason), after = run_with_good_session(live, make_server(live), too_fast)
    assert code == 1008 and "faster than real time" in reason
    assert after["closed_by_server"].get("1008") == 1


@pytest.mark.parametrize("garbage", ["odd bytes", "not json", "unknown type", "audio before start", "bad rate"])
def test_a_client_sending_garbage_is_closed_with_the_reason_and_the_others_are_served(live, garbage):
    async def bad(ws):
        if garbage == "audio before start":
            await ws.send_bytes(b"\x00\x01" * 100)
        elif garbage == "bad rate":
            await ws.send_json({"type": "start", "rate": "fast"})
        else:
            await _start(ws)
            await ws.send_bytes(live["audio"][:CHUNK].tobytes())
            if garbage == "odd bytes":
                await ws.send_bytes(b"\x01\x02\x03")
            elif garbage == "not json":
                await ws.send_str("hello {")
            else:
                await ws.send_json({"type": "reboot"})
        return await _receive_close(ws)

    (code, reason), _ = run_with_good_session(live, make_server(live), bad)
    assert code == 1003
    expected = {"odd bytes": "16-bit PCM", "not json": "JSON objects", "unknown type": "unknown message type",
                "audio before start": "first message", "bad rate": "first message"}[garbage]
    assert expected in reason


def test_an_oversized_message_closes_only_that_session(live):
    async def oversized(ws):
        await _start(ws)
        await ws.send_bytes(b"\x00\x00" * 40_000)  # 80 kB > the 32 kB limit
        return await _receive_close(ws)

    (code, _), _ = run_with_good_session(live, make_server(live), oversized)
    assert code == 1009


def test_a_client_that_disconnects_mid_word_leaves_the_others_served(live):
    async def vanish(ws):
        await _start(ws)
        speech_start = int(0.6 * RATE)  # inside the utterance: the pause before it is 0.5 s
        for i in range(0, speech_start, CHUNK):
            await ws.send_bytes(live["audio"][i:i + CHUNK].tobytes())
            await asyncio.sleep(CHUNK / RATE)
        ws._response.connection.transport.abort()  # no close frame: the TCP connection just ends
        return None, ""

    run_with_good_session(live, make_server(live), vanish)


def test_the_session_cap_refuses_the_next_client_with_a_reason(live):
    server = make_server(live, max_sessions=1)

    async def scenario():
        import aiohttp

        async with running(server) as base:
            good = asyncio.ensure_future(good_client(base, live["audio"][: int(1.5 * RATE)]))
            await asyncio.sleep(0.5)
            async with aiohttp.ClientSession() as http, http.ws_connect(base.replace("http", "ws") + "/ws") as ws:
                refused = await _receive_close(ws)
            got = await good
            return refused, got, await stats(base)

    (code, reason), got, after = asyncio.run(scenario())
    assert code == 1013 and "server full" in reason
    assert len(got["frames"]) > 20 and after["refused"] == 1


def test_two_sessions_batched_together_each_get_their_own_offline_frames(live):
    server = make_server(live)
    a = live["audio"][: int(1.6 * RATE)]
    b = np.ascontiguousarray(a[::-1])  # another sound entirely

    async def scenario():
        async with running(server) as base:
            got = await asyncio.gather(good_client(base, a), good_client(base, b))
            return got, await stats(base)

    (ga, gb), after = asyncio.run(scenario())
    for got, audio in ((ga, a), (gb, b)):
        expected = offline(live, audio)
        n = len(got["frames"])
        assert n >= len(expected) - 8
        assert np.abs(got["frames"] - expected[:n]).max() < 1e-3
    assert after["mean_batch_rows"] > 0 and after["frames"] == len(ga["frames"]) + len(gb["frames"])
    # each page reported five latencies of 200 ms: the percentiles are over them
    assert after["latency_ms_p50"] == 200 and after["latency_ms_p95"] == 200 and after["latency_reports"] == 10
    assert ga["ready"]["lookahead_ms"] == pytest.approx(server.lookahead_ms, abs=0.1)


def test_the_server_refuses_a_model_of_another_aam(live, corpus_with_another_aam):
    from synthesis.live.server import LiveError, load_server

    other = corpus_with_another_aam(live["corpus"].root)
    with pytest.raises(LiveError, match="trained for another AAM"):
        load_server(other, live["path"])


def test_a_server_offers_several_models_each_session_streams_its_own(live, tmp_path):
    """`live CORPUS MODEL --model NAME=OTHER`: a session asks for a model by name; its frames are that model's,
    its ready message and /stats give each model's look-ahead, and an unknown name is refused by name."""
    from swdnn.network import SWDNNConfig
    from swdnn.train import TrainConfig
    from synthesis.live.server import load_server
    from synthesis.models.swdnn import SWDNNModel

    short = SWDNNModel(SWDNNConfig(hidden=32, layers=1, audio_shift=11, visual_shift=1), TrainConfig(epochs=2),
                       device="cpu").fit(live["corpus"])
    short.save(tmp_path / "short.pt")
    server = load_server(live["corpus"].root, live["path"], others=[f"quick={tmp_path / 'short.pt'}"])
    audio = live["audio"][: int(1.5 * RATE)]

    async def scenario():
        async with running(server) as base:
            a, b = await asyncio.gather(good_client(base, audio), good_client(base, audio, model="quick"))
            refused = await bad_client(base, lambda ws: _start_unknown(ws))
            return a, b, refused, await stats(base)

    a, b, refused, after = asyncio.run(scenario())
    assert a["ready"]["model"] == "SW-DNN" and b["ready"]["model"] == "quick"
    assert b["ready"]["lookahead_ms"] == round(short.lookahead_ms, 1) < a["ready"]["lookahead_ms"]
    for got, model in ((a, live["model"]), (b, short)):
        expected = model.predict(audio.astype(np.float32) / 32768, RATE)
        n = len(got["frames"])
        assert n > 0.8 * len(expected) and np.abs(got["frames"] - expected[:n]).max() < 1e-2 * np.abs(expected).max()
    assert refused == (1003, "no model 'nobody'; this server has SW-DNN, quick")
    assert after["lookahead_ms"] == a["ready"]["lookahead_ms"]  # the default's
    assert [(m["name"], m["default"]) for m in after["models"]] == [("SW-DNN", True), ("quick", False)]
    assert after["models"][1]["lookahead_ms"] == b["ready"]["lookahead_ms"]


async def _start_unknown(ws):
    await ws.send_json({"type": "start", "rate": RATE, "model": "nobody"})
    msg = await ws.receive(timeout=10)
    return ws.close_code, msg.extra
