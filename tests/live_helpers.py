"""The live server in the test's own event loop, and WebSocket clients that behave or misbehave."""
from __future__ import annotations

import asyncio
import contextlib
import json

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
