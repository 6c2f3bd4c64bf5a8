"""The live server in the test's own event loop or as its own process, and WebSocket clients that behave or
misbehave."""
from __future__ import annotations

import asyncio
import contextlib
import json
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

RATE = 16000
CHUNK = 320  # 20 ms at 16 kHz


def speech(corpus, *, pause_s: float = 0.5) -> np.ndarray:
    """The tiny corpus's test utterance at 16 kHz between pauses, int16."""
    from synthesis.features.mfcc import resample
    from synthesis.media import mono

    x, r = corpus.audio(corpus.ids("test")[0])
    x = resample(mono(x).astype(np.float32), r, RATE)
    pad = np.zeros(int(pause_s * RATE), np.float32)
    return (np.clip(np.concatenate([pad, x, pad]), -1, 1) * 32767).astype("<i2")


@contextlib.contextmanager
def live_process(corpus, model):
    """`python -m synthesis live CORPUS MODEL` as a user runs it, on a free loopback port, until its face is
    served; yields (base URL, the line it printed on starting, ``/face.json``)."""
    from net import free_port

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "synthesis", "live", str(corpus), str(model), "--bind",
                             f"127.0.0.1:{port}"], cwd=Path(__file__).resolve().parent.parent,
                            stdout=subprocess.PIPE, text=True)
    base = f"http://127.0.0.1:{port}"
    try:
        banner = proc.stdout.readline()
        for _ in range(1200):
            if proc.poll() is not None:
                raise RuntimeError(f"the live server exited ({proc.returncode}): {banner}")
            try:
                face = json.load(urllib.request.urlopen(base + "/face.json", timeout=1))
                break
            except OSError:
                time.sleep(0.1)
        else:
            raise RuntimeError(f"the live server did not serve its face within 120 s: {banner}")
        yield base, banner, face
    finally:
        proc.terminate()
        proc.wait(30)


@contextlib.contextmanager
def live_page_with_sound(corpus, model, wav):
    """`synthesis live CORPUS MODEL` (:func:`live_process`) and its page in headless Chromium, at desktop size,
    whose fake microphone plays ``wav`` (looped), loaded and ready to start; yields (browser, page, base URL,
    the server's banner line, ``/face.json``)."""
    from playwright.sync_api import sync_playwright

    from chromium import DESKTOP, FAKE_MEDIA, launch

    with live_process(corpus, model) as (base, banner, face):
        with sync_playwright() as p:
            browser = launch(p, *FAKE_MEDIA, f"--use-file-for-fake-audio-capture={wav}")
            page = browser.new_context(viewport=DESKTOP).new_page()
            page.goto(base + "/")
            page.wait_for_function("!document.getElementById('live-start').disabled", timeout=60000)
            try:
                yield browser, page, base, banner, face
            finally:
                browser.close()


@contextlib.asynccontextmanager
async def running(server):
    """The server's app on a free loopback port; yields its base URL."""
    from aiohttp import web

    runner = web.AppRunner(server.app())
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    port = site._server.sockets[0].getsockname()[1]
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        await runner.cleanup()


async def good_client(base: str, audio: np.ndarray, *, chunk: int = CHUNK, pace: float = 1.0,
                      model: str | None = None) -> dict:
    """Stream ``audio`` at ``pace`` x real time in 20 ms chunks (to ``model``, else the server's default);
    return the frames received and the ready message."""
    import aiohttp

    frames = []
    async with aiohttp.ClientSession() as http, http.ws_connect(base.replace("http", "ws") + "/ws") as ws:
        await ws.send_json({"type": "start", "rate": RATE, **({"model": model} if model else {})})
        ready = json.loads((await ws.receive(timeout=60)).data)
        assert ready["type"] == "ready", ready

        async def send():
            for i in range(0, len(audio), chunk):
                await ws.send_bytes(audio[i:i + chunk].tobytes())
                await asyncio.sleep(chunk / RATE / pace)
            await asyncio.sleep(1.0)
            await ws.send_json({"type": "latency", "ms": [200.0] * 5})
            await asyncio.sleep(0.3)
            await ws.close()

        task = asyncio.get_running_loop().create_task(send())
        async for msg in ws:
            if msg.type == aiohttp.WSMsgType.BINARY:
                first, count, dims = np.frombuffer(msg.data[:12], "<u4")
                assert first == sum(len(f) for f in frames)  # in order, none missing
                frames.append(np.frombuffer(msg.data[12:], "<f4").reshape(count, dims))
        await task
    return {"frames": np.concatenate(frames) if frames else np.empty((0, 0)), "ready": ready}


async def stats(base: str) -> dict:
    import aiohttp

    async with aiohttp.ClientSession() as http, http.get(base + "/stats") as r:
        return await r.json()
