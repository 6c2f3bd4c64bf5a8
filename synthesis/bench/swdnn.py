"""``python -m synthesis bench swdnn``: the paper's network predicting (batched, streaming, end to end from a
file) and training, each beside a matrix product timed just before it."""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from swdnn.network import SWDNN, Normaliser, SWDNNConfig
from swdnn.train import default_device

from synthesis.bench import matmul_flops, timed
from synthesis.models.swdnn import SWDNNError, SWDNNModel

PAPER_MS_PER_PREDICTION = 0.1  # Taylor et al. 2016, section 4: about 0.1 ms per prediction on a GPU


def predict_file_ms_per_frame(model: SWDNNModel, *, rate: int = 44100, short_s: float = 3.0,
                              long_s: float = 300.0) -> dict:
    """``predict`` end to end, an audio file in and parameters out (:func:`synthesis.media.read_audio`
    then :meth:`SWDNNModel.predict`), per video frame: the difference between a ``long_s`` and a
    ``short_s`` WAV at ``rate`` Hz, so that start-up (imports, the first call) is left out.

    Returns ms per frame, wall and CPU (all threads), for the whole and its parts (read, MFCC, network, the
    rest gate's voice activity detection: :mod:`synthesis.models.rest`).
    """
    import tempfile

    from swdnn.network import predict as net_predict

    from synthesis.media import mono, read_audio, write_wav
    from synthesis.models.rest import rest_outside_speech

    rng = np.random.default_rng(0)
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        paths = {}
        for s in (short_s, long_s):
            n = int(s * rate)
            envelope = 0.5 + 0.5 * np.sin(2 * np.pi * 1.7 * np.arange(n) / rate)  # louder and quieter stretches
            paths[s] = Path(tmp) / f"{s:g}s.wav"
            write_wav(paths[s], (0.1 * envelope * rng.standard_normal(n)).astype(np.float32), rate)
        for s in (short_s, short_s, long_s):  # the first call warms up, the second is the short measurement
            stage, w0, c0 = {}, time.perf_counter(), time.process_time()
            audio, r = read_audio(paths[s])
            stage["read"] = (time.perf_counter() - w0, time.process_time() - c0)
            mf, frames = model.features(audio, r)
            stage["mfcc"] = (time.perf_counter() - w0, time.process_time() - c0)
            y = net_predict(model.net_, model.normaliser_, mf, frames)
            stage["network"] = (time.perf_counter() - w0, time.process_time() - c0)
            rest_outside_speech(y, mono(audio), r, fps=model.fps, rest=model.rest_, reach_s=model.gate_reach_s)
            stage["rest gate"] = (time.perf_counter() - w0, time.process_time() - c0)
            times[s] = (frames, stage)
    (n_short, short), (n_long, long) = times[short_s], times[long_s]
    out, prev = {}, (0.0, 0.0)
    for name in ("read", "mfcc", "network", "rest gate"):
        d = [(long[name][i] - short[name][i]) / (n_long - n_short) * 1000 for i in (0, 1)]
        out[name] = {"ms_wall": d[0] - prev[0], "ms_cpu": d[1] - prev[1]}
        prev = d
    out["total"] = {"ms_wall": prev[0], "ms_cpu": prev[1]}
    out["frames"] = n_long - n_short
    return out


def bench(*, device: str | None = None, visual_dims: int = 47, seconds_of_audio: float = 3.0) -> list[dict]:
    """Speed of the paper's network (3 x 2000, 32 x 25 inputs, 3 x ``visual_dims`` outputs).

    Each measurement is preceded by a large matrix product, timed the same way, so that its ratio
    compares rates of one moment on a machine shared with other processes.

    Returns
    -------
    list of dict: ``what``, ``ms`` (per prediction or per training sample), ``flops`` (achieved FLOP/s),
    ``matmul`` (the matrix product's FLOP/s just before), ``ratio`` (flops / matmul), maybe ``note``
    """
    import torch

    from swdnn.train import sgd, train_epoch

    from synthesis.features.mfcc import FrontEnd

    device = device or default_device()
    cuda = device.startswith("cuda")
    sync = torch.cuda.synchronize if cuda else (lambda: None)
    rows = []

    def row(what: str, seconds: float, flops_each: float, **extra) -> None:
        rows.append({"what": what, "ms": 1000 * seconds, "flops": flops_each / seconds, **extra})

    cfg = SWDNNConfig(visual_dims=visual_dims)
    torch.manual_seed(0)
    net = SWDNN(cfg).to(device).eval()
    f = cfg.flops_per_prediction()
    for batch in (4096, 1):
        x = torch.randn(batch, cfg.n_inputs, device=device)

        def forward():
            with torch.inference_mode():
                net(x)

        mm = matmul_flops(device)
        row(f"predict, batch {batch}", timed(forward, repeat=5 if batch > 1 else 50, sync=sync) / batch, f,
            matmul=mm)

    # Streaming: 10 ms chunks of audio through the MFCC front end and the network, on the CPU as live
    # input would be; its rate is bound by one small forward pass per frame, not by arithmetic.
    model = SWDNNModel(cfg, frontend=FrontEnd())
    model.net_ = SWDNN(cfg).eval()
    model.normaliser_ = Normaliser(np.zeros(cfg.n_mfcc, np.float32), np.ones(cfg.n_mfcc, np.float32),
                                   np.zeros(visual_dims, np.float32), np.ones(visual_dims, np.float32))
    model.rest_ = np.zeros(visual_dims, np.float32)  # a trained model's rest: the gate is timed as predict runs it
    rate = 16000
    audio = (0.1 * np.random.default_rng(0).normal(size=int(seconds_of_audio * rate))).astype(np.float32)
    model.predict(audio[:rate], rate)  # warm-up: the filterbank, the first forward pass
    mm = matmul_flops() if not cuda else float("nan")
    stream = model.stream(rate)
    chunk = rate // 100
    chunk_s, frames = [], 0
    for i in range(0, len(audio), chunk):
        tc = time.perf_counter()
        frames += len(stream.push(audio[i:i + chunk]))
        chunk_s.append(time.perf_counter() - tc)
    tc = time.perf_counter()
    frames += len(stream.finish())
    row("stream, 10 ms chunks (MFCC + network + rest gate, CPU)", (sum(chunk_s) + time.perf_counter() - tc) / frames, f,
        matmul=mm, note=f"latency = look-ahead {stream.lookahead_ms():.0f} ms + chunk 10 ms + compute "
                        f"{1000 * np.median(chunk_s):.1f} ms median, {1000 * max(chunk_s):.1f} ms worst per chunk")

    # End to end on the CPU, as `python -m synthesis predict` runs: a 44.1 kHz WAV in, parameters out.
    mm = matmul_flops()
    e2e = predict_file_ms_per_frame(model)
    parts = ", ".join(f"{k} {e2e[k]['ms_wall']:.3f}" for k in ("read", "mfcc", "network", "rest gate"))
    row("predict end to end, 44.1 kHz file (CPU)", e2e["total"]["ms_wall"] / 1000, f, matmul=mm,
        note=f"per video frame: {parts} ms; {e2e['total']['ms_cpu']:.3f} ms CPU (all threads); "
             f"300 s minus 3 s of audio", end_to_end=e2e)

    # Training: the training loop's own epoch function on synthetic frames; 3 x the forward FLOPs.
    samples = 16384 if cuda else 768  # a few dozen steps: enough for a rate, short on a loaded machine
    audio_t = torch.randn(samples + cfg.audio_window, cfg.n_mfcc, device=device)
    visual_t = torch.randn(samples + cfg.visual_window, visual_dims, device=device)
    ai = torch.arange(samples, device=device)[:, None] + torch.arange(cfg.audio_window, device=device)[None]
    vi = torch.arange(samples, device=device)[:, None] + torch.arange(cfg.visual_window, device=device)[None]
    order = torch.randperm(samples, device=device)
    for batch in (128, 256):
        netw = SWDNN(cfg).to(device)
        opt = sgd(netw, lr=1e-4, momentum=0.9)
        mm = matmul_flops(device)
        t = timed(lambda: train_epoch(netw, opt, audio_t, visual_t, ai, vi, order, batch), repeat=2,
                   sync=sync) / samples
        row(f"train, batch {batch}", t, 3 * f, matmul=mm, note=f"{1 / t:,.0f} samples/s")
    for r in rows:
        r["ratio"] = r["flops"] / r["matmul"]
    return rows


def cmd_bench(args) -> int:
    import torch

    if getattr(args, "threads", None):
        if args.threads < 1:
            raise SWDNNError(f"--threads {args.threads} must be at least 1")
        torch.set_num_threads(args.threads)
    device = default_device()
    name = torch.cuda.get_device_name() if device.startswith("cuda") else f"{torch.get_num_threads()} threads"
    print(f"SW-DNN bench on {device} ({name}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs); "
          f"the paper: {PAPER_MS_PER_PREDICTION} ms per prediction")
    rows = bench(device=device)
    print(f"{'':44s} {'ms':>8s} {'GFLOP/s':>8s} {'matmul':>8s} {'ratio':>6s}")
    for r in rows:
        extra = f"  {r['note']}" if "note" in r else ""
        if r["what"].startswith("predict, batch"):
            extra += f"  ({r['ms'] / PAPER_MS_PER_PREDICTION:.2f} x the paper's {PAPER_MS_PER_PREDICTION} ms)"
        print(f"{r['what']:44s} {r['ms']:8.4f} {r['flops'] / 1e9:8.1f} {r['matmul'] / 1e9:8.1f} "
              f"{r['ratio']:6.2f}{extra}")
    print("ms: per prediction, i.e. per video frame (predict, stream, end to end) or per training sample (train). matmul: GFLOP/s of a large "
          "float32 matrix product timed just before each row; ratio = GFLOP/s / matmul. Training counts 3 x "
          "the forward FLOPs.")
    return 0
