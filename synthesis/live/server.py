"""The live server (aiohttp): the page and its assets, the face once, the audio WebSocket, stats, file mode.

Routes::

    GET  /                 the page (static/index.html); /static/... its scripts and style
    GET  /face.json        the AAM as the page draws it (live/face.py), and the stream's fps, rate, look-ahead
    GET  /face.bin         its images (texture basis 8-bit, the rest loop's frames as JPEG)
    GET  /ws               the audio WebSocket (wire format: docs/live.md)
    GET  /stats            {"sessions", "frames", "latency_ms_p50", "latency_ms_p95", ...}
    POST /file             a sound file in the body -> its trajectory (JSON) and an id
    GET  /file/{id}.{ext}  that result as mp4 (rendered as `render` renders), npy, csv or json
"""
from __future__ import annotations

import asyncio
import json
import os
import secrets
import tempfile
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from importlib import resources
from pathlib import Path

import numpy as np
from aiohttp import WSMsgType, web

from .face import face_payload
from .loop import canvas_loop, rest_loop
from .session import TOO_BIG, TRY_LATER, UNSUPPORTED, Batcher, ClientError, LatencyHistogram, Limits, Session

STATIC = Path(str(resources.files("synthesis.live") / "static"))
MAX_FILE_BYTES = 32 * 1024 * 1024  # an uploaded sound file
MAX_FILE_SECONDS = 120.0
KEPT_FILES = 8  # file-mode results kept for download, most recent first
MAX_LATENCY_VALUES = 240  # per latency report


class LiveError(ValueError):
    """A model, corpus or setting the live server cannot use; the message names it."""


class LiveServer:
    """The state of one server process: the models, the AAM, the sessions, the counters.

    ``model`` is the default; ``others`` (name -> model) are the other choices the page offers, each
    with its own look-ahead (a user can hear and see the difference). All draw the same AAM, over ``loop``
    (a :class:`synthesis.live.loop.RestLoop`; by default the canvas frame).
    """

    def __init__(self, model, aam, *, landmark_names=None, limits: Limits = Limits(), name: str = "SW-DNN",
                 others: dict | None = None, sources: dict | None = None, loop=None):
        self.models = {name: model, **(others or {})}
        for key, m in self.models.items():
            n = (sources or {}).get(key, key)  # what to call it in a refusal: its file where known
            if m.kind != "swdnn" or not hasattr(m, "stream"):
                raise LiveError(f"{n}: the live page needs a streaming model (SW-DNN), got a {m.kind!r} model")
            if m.aam_hash != aam.hash:
                raise LiveError(f"{n}: the model was trained for another AAM (hash {m.aam_hash[:12]}), "
                                f"the corpus's is {aam.hash[:12]}")
            if m.frontend.rate != model.frontend.rate or m.fps != model.fps:
                raise LiveError(f"{n}: its front end ({m.frontend.rate} Hz, {m.fps} fps) differs from the default "
                                f"model's ({model.frontend.rate} Hz, {model.fps} fps)")
        self.model, self.default, self.aam, self.limits = model, name, aam, limits
        self.names = landmark_names
        self.rate = model.frontend.rate  # the page captures at the front end's rate: no resampling
        self.lookahead_ms = model.lookahead_ms
        for m in self.models.values():
            m.predict(np.zeros(self.rate, np.float32), self.rate)  # imports, filterbank, first pass: not in a session
        self.loop = loop or canvas_loop(aam, model.fps, "no corpus rest loop given")
        self.face_json, self.face_bin = face_payload(
            aam, self.loop, landmark_names=landmark_names, fps=model.fps, rate=self.rate, lookahead_ms=self.lookahead_ms,
            model=name, models=[{"name": n, "lookahead_ms": round(m.lookahead_ms, 1)} for n, m in self.models.items()])
        self.latency = LatencyHistogram()
        self.frames = 0  # frames sent to pages since the start
        self.refused = 0
        self.closed_by_server: dict[str, int] = {}
        self.batch_rows = 0
        self.busy_s = 0.0  # time the batch thread spent in steps
        self._next_sid = 0
        self.files: OrderedDict[str, dict] = OrderedDict()
        self._file_pool = ThreadPoolExecutor(1, thread_name_prefix="live-file")
        self.batcher: Batcher | None = None

    def _on_step(self, sessions: int, rows: int, seconds: float) -> None:
        self.batch_rows += rows
        self.busy_s += seconds

    # ------------------------------------------------------------------------------------------ app
    def app(self) -> web.Application:
        app = web.Application(client_max_size=MAX_FILE_BYTES)
        app.router.add_get("/", self.index)
        app.router.add_static("/static/", STATIC, follow_symlinks=False)
        app.router.add_get("/face.json", self.face_description)
        app.router.add_get("/face.bin", self.face_images)
        app.router.add_get("/ws", self.websocket)
        app.router.add_get("/stats", self.stats)
        app.router.add_post("/file", self.file_upload)
        app.router.add_get("/file/{fid}.{ext}", self.file_download)
        app.on_startup.append(self._start)
        app.on_cleanup.append(self._stop)
        return app

    async def _start(self, app) -> None:
        self.batcher = Batcher(on_step=self._on_step)
        self._batcher_task = asyncio.get_running_loop().create_task(self.batcher.run())

    async def _stop(self, app) -> None:
        self._batcher_task.cancel()
        self.batcher.close()
        self._file_pool.shutdown(wait=False, cancel_futures=True)

    async def index(self, request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-cache"})

    async def face_description(self, request) -> web.Response:
        return web.Response(body=self.face_json, content_type="application/json",
                            headers={"Cache-Control": "no-cache"})

    async def face_images(self, request) -> web.Response:
        resp = web.Response(body=self.face_bin, content_type="application/octet-stream",
                            headers={"Cache-Control": "no-cache"})
        resp.enable_compression()
        return resp

    async def stats(self, request) -> web.Response:
        p50, p95 = self.latency.percentile(50), self.latency.percentile(95)
        return web.json_response({
            "sessions": len(self.batcher.sessions) if self.batcher else 0, "frames": self.frames,
            "latency_ms_p50": p50, "latency_ms_p95": p95, "latency_reports": self.latency.n,
            "lookahead_ms": round(self.lookahead_ms, 1), "max_sessions": self.limits.max_sessions,
            "models": [{"name": n, "lookahead_ms": round(m.lookahead_ms, 1), "default": n == self.default}
                       for n, m in self.models.items()],
            "refused": self.refused, "closed_by_server": self.closed_by_server,
            "batches": self.batcher.steps if self.batcher else 0, "busy_s": round(self.busy_s, 3),
            "mean_batch_rows": round(self.batch_rows / self.batcher.steps, 2) if self.batcher and self.batcher.steps else None,
        })

    # ------------------------------------------------------------------------------------ websocket
    async def websocket(self, request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(max_msg_size=self.limits.max_message_bytes, heartbeat=30)
        await ws.prepare(request)
        batcher = self.batcher
        if len(batcher.sessions) >= self.limits.max_sessions:
            self.refused += 1
            await ws.close(code=TRY_LATER, message=f"server full: {self.limits.max_sessions} live sessions "
                                                   f"already; try again later".encode())
            return ws
        session = None
        writer = None
        try:
            session = await self._handshake(ws)
            self._next_sid += 1
            batcher.sessions.add(session)
            writer = asyncio.get_running_loop().create_task(self._writer(ws, session))
            await ws.send_json({"type": "ready", "session": session.sid, "fps": self.model.fps, "rate": session.rate,
                                "model": session.model_name, "lookahead_ms": round(session.model.lookahead_ms, 1),
                                "n_params": self.aam.n_params})
            async for msg in ws:
                if session.closed:
                    break
                if msg.type == WSMsgType.BINARY:
                    session.add_audio(msg.data)
                    batcher.notify()
                elif msg.type == WSMsgType.TEXT:
                    self._control(session, msg.data)
                elif msg.type == WSMsgType.ERROR:
                    raise ClientError(TOO_BIG if ws.close_code == TOO_BIG else UNSUPPORTED, str(ws.exception()))
        except ClientError as exc:
            if session is not None:
                session.fail(exc)  # its writer sends what is queued, then closes with the reason
            else:
                self._close_reason(exc)
                await ws.close(code=exc.code, message=exc.reason[:120].encode())
        finally:
            if session is not None:
                session.closed = True
                batcher.sessions.discard(session)
                if session.error is None:
                    session.fail(ClientError(1000, "bye"))
            if writer is not None:
                await writer
        return ws

    async def _handshake(self, ws) -> Session:
        try:
            msg = await ws.receive(timeout=self.limits.start_timeout_s)
        except asyncio.TimeoutError:
            raise ClientError(UNSUPPORTED, f"no start message within {self.limits.start_timeout_s:g} s") from None
        if msg.type != WSMsgType.TEXT:
            raise ClientError(UNSUPPORTED, 'the first message must be {"type": "start", "rate": HZ}')
        start = _json_object(msg.data)
        rate = start.get("rate")
        if start.get("type") != "start" or not isinstance(rate, int) or not self.limits.min_rate <= rate <= self.limits.max_rate:
            raise ClientError(UNSUPPORTED, f'the first message must be {{"type": "start", "rate": HZ}} with HZ an '
                                           f'integer in [{self.limits.min_rate}, {self.limits.max_rate}]')
        name = start.get("model", self.default)
        if name not in self.models:
            raise ClientError(UNSUPPORTED, f"no model {str(name)[:40]!r}; this server has {', '.join(self.models)}")
        return Session(self._next_sid, self.models[name], rate, self.limits, model_name=name)

    def _control(self, session: Session, text: str) -> None:
        msg = _json_object(text)
        if msg.get("type") == "latency":
            values = msg.get("ms")
            if not isinstance(values, list) or len(values) > MAX_LATENCY_VALUES or \
                    not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
                raise ClientError(UNSUPPORTED, f'a latency report is {{"type": "latency", "ms": [numbers]}}, '
                                               f'at most {MAX_LATENCY_VALUES} a message')
            # a page may report no more frames than it was sent
            values = values[:max(0, session.frames - session.reported)]
            session.reported += self.latency.add(values)
        else:
            raise ClientError(UNSUPPORTED, f"unknown message type {msg.get('type')!r}; known: latency")

    async def _writer(self, ws, session: Session) -> None:
        """Send the session's frames in order; on its end, close the socket with the reason."""
        while True:
            msg = await session.outbox.get()
            if msg is None:
                break
            try:
                await ws.send_bytes(msg)
            except (ConnectionError, RuntimeError):
                break
            self.frames += int.from_bytes(msg[4:8], "little")
        err = session.error
        if err is not None and not ws.closed:
            if err.code != 1000:
                self._close_reason(err)
            await ws.close(code=err.code, message=err.reason[:120].encode())

    def _close_reason(self, exc: ClientError) -> None:
        key = str(exc.code)
        self.closed_by_server[key] = self.closed_by_server.get(key, 0) + 1

    # ------------------------------------------------------------------------------------ file mode
    async def file_upload(self, request) -> web.Response:
        try:
            body = await request.read()
        except web.HTTPRequestEntityTooLarge:
            raise web.HTTPRequestEntityTooLarge(max_size=MAX_FILE_BYTES, actual_size=request.content_length or 0,
                                                text=f"sound files up to {MAX_FILE_BYTES // 2**20} MB") from None
        if not body:
            raise web.HTTPBadRequest(text="no sound file in the request body")
        name = Path(request.query.get("name", "sound")).name[:80] or "sound"
        model = self.models.get(request.query.get("model", self.default))
        if model is None:
            raise web.HTTPBadRequest(text=f"no model {request.query['model'][:40]!r}; this server has {', '.join(self.models)}")
        try:
            result = await asyncio.get_running_loop().run_in_executor(self._file_pool, self._predict_file, body, name,
                                                                      model)
        except ValueError as exc:
            raise web.HTTPBadRequest(text=f"{name}: {exc}") from None
        fid = secrets.token_urlsafe(12)
        self.files[fid] = result
        while len(self.files) > KEPT_FILES:
            old = self.files.popitem(last=False)[1]
            if old.get("mp4"):
                Path(old["mp4"]).unlink(missing_ok=True)
        params = result["params"]
        return web.json_response({"id": fid, "name": name, "fps": self.model.fps, "frames": len(params),
                                  "n_params": params.shape[1], "duration_s": result["duration_s"],
                                  "params": np.round(params.astype(np.float64), 4).tolist()})

    def _predict_file(self, body: bytes, name: str, model) -> dict:
        from synthesis.media import MediaError, read_audio

        with tempfile.TemporaryDirectory(prefix="live-file-") as tmp:
            path = Path(tmp) / "upload"
            path.write_bytes(body)
            try:
                samples, rate = read_audio(path)
            except MediaError as exc:
                raise ValueError(str(exc).replace(str(path), "the file")) from None
        duration = len(samples) / rate
        if duration > MAX_FILE_SECONDS:
            raise ValueError(f"{duration:.0f} s of audio; the page takes at most {MAX_FILE_SECONDS:.0f} s")
        params = model.predict(samples, rate)
        return {"name": name, "samples": samples, "rate": rate, "params": np.asarray(params, np.float32),
                "duration_s": round(duration, 3), "mp4": None}

    async def file_download(self, request) -> web.StreamResponse:
        from synthesis import trajectories

        fid, ext = request.match_info["fid"], request.match_info["ext"]
        result = self.files.get(fid)
        if result is None:
            raise web.HTTPNotFound(text="no such result (results are kept for the last 8 files)")
        stem = Path(result["name"]).stem or "sound"
        disposition = {"Content-Disposition": f'attachment; filename="{stem}.{ext}"'}
        if ext == "mp4":
            if result["mp4"] is None:
                result["mp4"] = await asyncio.get_running_loop().run_in_executor(self._file_pool, self._render, result)
            return web.FileResponse(result["mp4"], headers={**disposition, "Content-Type": "video/mp4"})
        if ext not in trajectories.FORMATS:
            raise web.HTTPNotFound(text=f"formats: mp4, {', '.join(trajectories.FORMATS)}")
        data = trajectories.encode(ext, result["params"], fps=self.model.fps, aam=self.aam,
                                   landmark_names=self.names, model="SW-DNN")
        types = {"npy": "application/octet-stream", "csv": "text/csv", "json": "application/json"}
        return web.Response(body=data, headers={**disposition, "Content-Type": types[ext]})

    def _render(self, result: dict) -> str:
        from synthesis.render import render_clip

        fd, path = tempfile.mkstemp(prefix="live-", suffix=".mp4")
        os.close(fd)
        render_clip(self.aam, result["params"], result["samples"], result["rate"], path, fps=self.model.fps,
                    name=result["name"])
        return path


def _json_object(text: str) -> dict:
    try:
        msg = json.loads(text)
    except ValueError:
        raise ClientError(UNSUPPORTED, "text messages must be JSON objects") from None
    if not isinstance(msg, dict):
        raise ClientError(UNSUPPORTED, "text messages must be JSON objects")
    return msg


def parse_bind(bind: str) -> tuple[str, int]:
    host, sep, port = bind.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) < 65536:
        raise LiveError(f"--bind {bind!r} must be HOST:PORT, e.g. 127.0.0.1:8766")
    return host.strip("[]") or "127.0.0.1", int(port)


def load_server(corpus_dir, model_path, *, others: list[str] = (), limits: Limits = Limits()) -> LiveServer:
    """The server of ``model_path`` (the default, named SW-DNN) and ``others`` (``NAME=MODEL`` or ``MODEL``,
    named by the file's stem)."""
    from synthesis.features.aam import AAM
    from synthesis.corpus import Corpus
    from synthesis.models import load_model, parse_named_models

    corpus = Corpus(corpus_dir)
    aam = AAM.load(corpus.aam_path)
    model = load_model(model_path)
    extra, sources = {}, {}
    for name, path in parse_named_models(list(others)):
        name = name or Path(path).stem
        if name in extra or name == "SW-DNN":
            raise LiveError(f"--model {path}: the name {name!r} is taken; name it with NAME=MODEL")
        extra[name], sources[name] = load_model(path), path
    return LiveServer(model, aam, landmark_names=corpus.meta.get("landmark_names"), limits=limits, others=extra,
                      sources={"SW-DNN": model_path, **sources}, loop=rest_loop(corpus, aam))


def cmd_live(args) -> int:
    import torch

    if args.threads < 1:
        raise LiveError(f"--threads {args.threads} must be at least 1")
    torch.set_num_threads(args.threads)
    host, port = parse_bind(args.bind)
    if args.max_sessions < 1:
        raise LiveError(f"--max-sessions {args.max_sessions} must be at least 1")
    server = load_server(args.corpus, args.model, others=args.other_model or [],
                         limits=Limits(max_sessions=args.max_sessions))
    looks = ", ".join(f"{n} {m.lookahead_ms:.0f} ms" for n, m in server.models.items())
    print(f"live: http://{host}:{port}/  (look-ahead {looks}; at most {args.max_sessions} "
          f"sessions, {torch.get_num_threads()} torch threads); the face rests on {server.loop.describe()}; "
          "Ctrl-C stops", flush=True)
    web.run_app(server.app(), host=host, port=port, print=None, access_log=None, shutdown_timeout=2)
    return 0
