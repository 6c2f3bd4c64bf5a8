"""``python -m synthesis bench live``: latency of one session, and how many sessions at once stay real-time.

The server runs as ``python -m synthesis live`` in its own process, as in use. Each simulated client is a
real WebSocket client that sends a corpus utterance (looped, with a pause between repeats) in 20 ms
chunks, each at the moment its last sample would have been captured from a microphone, and times every
frame from the moment its sound occurred (``t0 + k / fps``) to its arrival: the page's latency less the
paint (at most one display refresh). It reports its latencies as a page does, so ``/stats`` fills too.
A step of N sessions is real-time when every session's 95th percentile stays within the look-ahead plus
60 ms and every session receives the frames its audio is owed. The clients share the machine with the
server, so the count is a lower bound.
"""
from __future__ import annotations

import asyncio
import json
import os
import socket
import subprocess
import sys
import time
import urllib.request

import numpy as np

CHUNK_S = 0.02
MARGIN_MS = 60.0  # the bound: look-ahead + 60 ms at the 95th percentile


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def speech_loop(corpus_dir, *, rate: int, pause_s: float = 0.6) -> np.ndarray:
    """The corpus's test utterances at ``rate``, each followed by ``pause_s`` of silence, as int16."""
    from synthesis.features.mfcc import resample
    from synthesis.corpus import Corpus
    from synthesis.media import mono

    corpus = Corpus(corpus_dir)
    parts = []
    for utt in (corpus.ids("test") + corpus.ids("val"))[:2] or corpus.ids()[:2]:
        x, r = corpus.audio(utt)
        parts += [resample(mono(x).astype(np.float32), r, rate), np.zeros(int(pause_s * rate), np.float32)]
    return (np.clip(np.concatenate(parts), -1, 1) * 32767).astype("<i2")


async def client(url: str, audio: np.ndarray, *, rate: int, seconds: float, warmup_s: float, offset: float):
    """Stream ``seconds`` of ``audio`` (looped) in real time; return (latencies ms, frames, fps, look-ahead)."""
    import aiohttp

    chunk = int(CHUNK_S * rate)
    lat, frames, report = [], 0, []
    async with aiohttp.ClientSession() as http, http.ws_connect(url, max_msg_size=0) as ws:
        await ws.send_json({"type": "start", "rate": rate})
        ready = json.loads((await ws.receive(timeout=30)).data)
        if ready.get("type") != "ready":
            raise RuntimeError(f"refused: {ready}")
        fps = ready["fps"]
        await asyncio.sleep(offset)
        t0 = time.monotonic()
        n_chunks = int(seconds / CHUNK_S)

        async def send():
            for i in range(n_chunks):
                due = t0 + (i + 1) * CHUNK_S
                await asyncio.sleep(max(0.0, due - time.monotonic()))
                start = (i * chunk) % (len(audio) - chunk)
                await ws.send_bytes(audio[start:start + chunk].tobytes())
                if report and i % 50 == 0:
                    await ws.send_json({"type": "latency", "ms": report[:240]})
                    del report[:240]
            await asyncio.sleep(0.5)  # the last frames
            await ws.close()

        sender = asyncio.get_running_loop().create_task(send())
        async for msg in ws:
            if msg.type != aiohttp.WSMsgType.BINARY:
                continue
            now = time.monotonic()
            first, count, _ = np.frombuffer(msg.data[:12], "<u4")
            for k in range(int(first), int(first + count)):
                ms = 1000 * (now - (t0 + k / fps))
                report.append(round(ms, 1))
                if k / fps >= warmup_s:
                    lat.append(ms)
            frames += int(count)
        await sender
    return np.array(lat), frames, fps, float(ready["lookahead_ms"])


async def step(url: str, audio: np.ndarray, n: int, *, rate: int, seconds: float) -> dict:
    rng = np.random.default_rng(n)
    results = await asyncio.gather(*[client(url, audio, rate=rate, seconds=seconds, warmup_s=1.0,
                                            offset=float(rng.uniform(0, CHUNK_S))) for _ in range(n)],
                                   return_exceptions=True)
    failed = [r for r in results if isinstance(r, BaseException)]
    ok = [r for r in results if not isinstance(r, BaseException)]
    if not ok:
        raise RuntimeError(f"every session failed: {failed[0]!r}")
    lookahead, fps = ok[0][3], ok[0][2]
    owed = int((seconds - (lookahead + 100) / 1000) * fps)  # frames whose sound is old enough
    per_p95 = [float(np.percentile(r[0], 95)) if len(r[0]) else float("inf") for r in ok]
    allv = np.concatenate([r[0] for r in ok] + [np.array([np.inf])] * (not any(len(r[0]) for r in ok)))
    bound = lookahead + MARGIN_MS
    realtime = not failed and all(p <= bound for p in per_p95) and all(r[1] >= owed for r in ok)
    return {"sessions": n, "failed": len(failed), "p50": float(np.percentile(allv, 50)),
            "p95": float(np.percentile(allv, 95)), "worst_p95": max(per_p95),
            "min_frames": min(r[1] for r in ok), "owed": owed, "lookahead": lookahead, "bound": bound,
            "realtime": realtime}


def matmul_gflops(n: int = 1024) -> float:
    """Best of 3 one-thread n^3 float32 products, GFLOP/s: how much of the machine is free right now
    (:func:`synthesis.bench.matmul_flops` on one thread)."""
    import torch

    from synthesis.bench import matmul_flops

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return matmul_flops(n=n) / 1e9
    finally:
        torch.set_num_threads(threads)


def cmd_bench(args) -> int:
    from synthesis.corpus import Corpus

    counts = sorted({int(c) for c in args.sessions.split(",")})
    if not counts or counts[0] < 1:
        raise ValueError(f"--sessions {args.sessions!r}: comma-separated counts of at least 1")
    Corpus(args.corpus)  # a clear error before starting anything
    port = _free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "synthesis", "live", str(args.corpus), str(args.model), "--bind",
           f"127.0.0.1:{port}", "--max-sessions", str(max(counts) + 1)]
    if args.threads:
        cmd += ["--threads", str(args.threads)]
    server = subprocess.Popen(cmd, env=env)
    try:
        base = f"http://127.0.0.1:{port}"
        for _ in range(600):
            if server.poll() is not None:
                raise RuntimeError(f"the live server exited ({server.returncode})")
            try:
                stats = json.load(urllib.request.urlopen(base + "/stats", timeout=1))
                break
            except OSError:
                time.sleep(0.1)
        else:
            raise RuntimeError("the live server did not start within 60 s")
        face = json.load(urllib.request.urlopen(base + "/face.json"))
        rate = int(face["rate"])
        audio = speech_loop(args.corpus, rate=rate)
        print(f"bench live: {args.model} on {os.cpu_count()} CPUs; look-ahead {face['lookahead_ms']:.0f} ms, "
              f"bound = look-ahead + {MARGIN_MS:.0f} ms; {args.seconds:.0f} s of speech per session and step")
        print(f"{'sessions':>8s} {'p50 ms':>8s} {'p95 ms':>8s} {'worst p95':>10s} {'frames':>12s} {'batch rows':>10s} "
              f"{'busy':>5s} {'matmul':>7s}  real-time")
        rows, best = [], 0
        for n in counts:
            mm = matmul_gflops()
            before = json.load(urllib.request.urlopen(base + "/stats"))
            t_step = time.monotonic()
            r = asyncio.run(step(f"ws://127.0.0.1:{port}/ws", audio, n, rate=rate, seconds=args.seconds))
            after = json.load(urllib.request.urlopen(base + "/stats"))
            busy = (after["busy_s"] - before["busy_s"]) / (time.monotonic() - t_step)
            steps = after["batches"] - before["batches"]
            rows_per = ((after["mean_batch_rows"] or 0) * after["batches"] - (before["mean_batch_rows"] or 0)
                        * before["batches"]) / max(steps, 1)
            rows.append(r)
            print(f"{n:8d} {r['p50']:8.0f} {r['p95']:8.0f} {r['worst_p95']:10.0f} {r['min_frames']:5d}/{r['owed']:<6d} "
                  f"{rows_per:10.1f} {busy:5.2f} {mm:7.0f}  {'yes' if r['realtime'] else 'NO'}"
                  + (f" ({r['failed']} sessions failed)" if r["failed"] else ""), flush=True)
            if r["realtime"]:
                best = n
            elif n > 1 and args.stop_early:
                break
        one = next((r for r in rows if r["sessions"] == 1), None)
        if one:
            print(f"one session: latency p95 {one['p95']:.0f} ms = look-ahead {one['lookahead']:.0f} ms + "
                  f"{one['p95'] - one['lookahead']:.0f} ms (bound: + {MARGIN_MS:.0f} ms): "
                  f"{'met' if one['p95'] <= one['bound'] else 'NOT met'}")
        print(f"simultaneous real-time sessions: {best} (the most tested that stayed within the bound)")
        print("frames: the fewest any session received / the frames its audio was owed; batch rows: network rows "
              "per forward pass; busy: share of the time the server's batch thread was working; matmul: GFLOP/s "
              "of a one-thread 1024^3 float32 product in this process just before the step (the machine's state)")
        stats = json.load(urllib.request.urlopen(base + "/stats"))
        print(f"/stats: {json.dumps(stats)}")
    finally:
        server.terminate()
        try:
            server.wait(15)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
    return 0
