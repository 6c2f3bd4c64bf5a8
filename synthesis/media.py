"""Audio and video files: WAV and any-format audio reading, browser-playable MP4 writing and probing.

Everything that touches a media container goes through here, so the encoder settings are the same for
every clip (ground truth, SW-DNN and HMMI alike) and nothing else in the project imports PyAV.
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Iterable

import numpy as np

#: One H.264 setting for every clip, so that no clip's encoding tells its condition.
VIDEO_CODEC = "libx264"
VIDEO_PRESET = "veryfast"  # ~870 fps at 256x256 here; medium is ~2x slower for a few % fewer bytes
VIDEO_CRF = 18
AUDIO_CODEC = "aac"
AUDIO_BITRATE = 128_000


class MediaError(ValueError):
    """A media file that cannot be read or written as asked; the message names the file and the reason."""


def frame_count(duration_s: float, fps: float) -> int:
    """Number of video frames for a recording of ``duration_s`` seconds: frame k covers [k/fps, (k+1)/fps).

    The contract between the corpus, the features and the models: a model's prediction for an audio file
    has exactly this many frames, as its ground-truth ``visual.npy`` does.
    """
    return int(np.floor(duration_s * fps + 0.5))


# ----------------------------------------------------------------------------------------------- audio
def read_audio(path: str | os.PathLike) -> tuple[np.ndarray, int]:
    """Decode any audio file PyAV knows (WAV, FLAC, MP3, the audio of an MP4, ...).

    Returns
    -------
    samples : np.ndarray [shape=(n,) mono or (n, channels)], float32 in [-1, 1]
    rate : int, Hz
    """
    import av

    path = Path(path)
    if not path.is_file():
        raise MediaError(f"{path}: no such file")
    try:
        with av.open(str(path)) as container:
            if not container.streams.audio:
                raise MediaError(f"{path}: not an audio file (no audio stream)")
            stream = container.streams.audio[0]
            rate = stream.codec_context.sample_rate
            chunks = []
            for frame in container.decode(stream):
                a = frame.to_ndarray()
                if frame.format.is_planar:  # (channels, n)
                    a = a.T
                else:  # (1, n * channels), interleaved
                    a = a.reshape(-1, len(frame.layout.channels))
                chunks.append(_to_float32(a))
    except MediaError:
        raise
    except Exception as exc:  # PyAV raises many classes; the user needs the file and the reason
        raise MediaError(f"{path}: not a readable audio file ({exc})") from exc
    if not chunks or sum(len(c) for c in chunks) == 0:
        raise MediaError(f"{path}: the audio is empty")
    samples = np.concatenate(chunks, axis=0)
    if samples.shape[1] == 1:
        samples = samples[:, 0]
    return samples, int(rate)


def _to_float32(a: np.ndarray) -> np.ndarray:
    if a.dtype == np.int16:
        return a.astype(np.float32) / 32768.0
    if a.dtype == np.int32:
        return a.astype(np.float32) / 2147483648.0
    if a.dtype == np.uint8:
        return (a.astype(np.float32) - 128.0) / 128.0
    return a.astype(np.float32)


def write_wav(path: str | os.PathLike, samples: np.ndarray, rate: int) -> None:
    """Write 16-bit PCM WAV, atomically. ``samples``: (n,) or (n, channels), float in [-1, 1]."""
    from scipy.io import wavfile

    pcm = np.clip(np.round(np.asarray(samples, dtype=np.float64) * 32767.0), -32768, 32767).astype(np.int16)
    with _atomic(path) as tmp:
        wavfile.write(tmp, int(rate), pcm)


def mono(samples: np.ndarray) -> np.ndarray:
    """Mix (n, channels) down to (n,); mono passes through."""
    samples = np.asarray(samples, dtype=np.float32)
    if samples.ndim == 1:
        return samples
    if samples.ndim != 2:
        raise MediaError(f"audio must be (samples,) or (samples, channels), got shape {samples.shape}")
    return samples.mean(axis=1)


# ----------------------------------------------------------------------------------------------- video
def write_mp4(
    path: str | os.PathLike,
    frames: Iterable[np.ndarray],
    *,
    fps: int | Fraction,
    audio: np.ndarray | None = None,
    rate: int | None = None,
) -> int:
    """Encode RGB frames (each (h, w, 3) uint8, even h and w) and optional audio as H.264 yuv420p + AAC MP4.

    Both streams start at time 0. The file is written to a temporary name and renamed when complete,
    so a failure never leaves a half-written clip. Returns the number of frames written.
    """
    import av

    path = Path(path)
    n = 0
    with _atomic(path, suffix=".mp4") as tmp:
        # bitexact: no encoder version string in the container; nothing but what playback needs
        with av.open(tmp, "w", format="mp4", options={"fflags": "+bitexact"}) as out:
            out.metadata.clear()
            vs = None
            for frame in frames:
                frame = np.ascontiguousarray(frame)
                if vs is None:
                    h, w = frame.shape[:2]
                    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
                        raise MediaError(f"{path}: frames must be (h, w, 3) uint8, got {frame.shape} {frame.dtype}")
                    if h % 2 or w % 2:
                        raise MediaError(f"{path}: frame size {w}x{h} must be even for yuv420p")
                    vs = out.add_stream(VIDEO_CODEC, rate=fps, options={"preset": VIDEO_PRESET, "crf": str(VIDEO_CRF)})
                    vs.width, vs.height, vs.pix_fmt = w, h, "yuv420p"
                    vs.time_base = Fraction(1, fps)
                    if audio is not None:
                        as_ = _add_audio_stream(out, rate)
                vf = av.VideoFrame.from_ndarray(frame, format="rgb24")
                vf.pts = n
                for packet in vs.encode(vf):
                    out.mux(packet)
                n += 1
            if vs is None:
                raise MediaError(f"{path}: no frames to write")
            for packet in vs.encode():
                out.mux(packet)
            if audio is not None:
                _encode_audio(out, as_, mono(audio), rate)
    return n


def _add_audio_stream(out, rate):
    if not rate:
        raise MediaError("audio given without its rate")
    stream = out.add_stream(AUDIO_CODEC, rate=int(rate))
    stream.bit_rate = AUDIO_BITRATE
    stream.layout = "mono"
    return stream


def _encode_audio(out, stream, samples: np.ndarray, rate: int) -> None:
    import av

    samples = np.clip(samples.astype(np.float32), -1.0, 1.0)
    block = 1024 * 16
    for start in range(0, len(samples), block):
        chunk = samples[start : start + block][None, :]
        af = av.AudioFrame.from_ndarray(np.ascontiguousarray(chunk), format="flt", layout="mono")
        af.sample_rate = int(rate)
        af.pts = start
        af.time_base = Fraction(1, int(rate))
        for packet in stream.encode(af):
            out.mux(packet)
    for packet in stream.encode():
        out.mux(packet)


@dataclass(frozen=True)
class VideoInfo:
    width: int
    height: int
    fps: float
    frames: int  # decoded frame count
    video_codec: str
    pix_fmt: str
    audio_codec: str | None
    audio_rate: int | None
    video_start_s: float
    audio_start_s: float | None
    duration_s: float
    video_duration_s: float  # the stream's own length, s (the container's duration is the longer stream's)
    audio_duration_s: float | None


def probe_mp4(path: str | os.PathLike, *, count_frames: bool = True) -> VideoInfo:
    """Open a video file, decode it and describe it; :class:`MediaError` if it is not a playable video."""
    import av

    path = Path(path)
    try:
        with av.open(str(path)) as c:
            if not c.streams.video:
                raise MediaError(f"{path}: no video stream")
            v = c.streams.video[0]
            a = c.streams.audio[0] if c.streams.audio else None
            v_start = float(v.start_time * v.time_base) if v.start_time is not None else 0.0
            a_start = float(a.start_time * a.time_base) if a is not None and a.start_time is not None else None
            v_length = float(v.duration * v.time_base) if v.duration else 0.0
            a_length = float(a.duration * a.time_base) if a is not None and a.duration else None
            n = 0
            if count_frames:
                for _ in c.decode(v):
                    n += 1
            else:
                n = v.frames
            info = VideoInfo(
                width=v.codec_context.width,
                height=v.codec_context.height,
                fps=float(v.average_rate) if v.average_rate else 0.0,
                frames=n,
                video_codec=v.codec_context.name,
                pix_fmt=v.codec_context.pix_fmt or "",
                audio_codec=a.codec_context.name if a is not None else None,
                audio_rate=a.codec_context.sample_rate if a is not None else None,
                video_start_s=v_start,
                audio_start_s=a_start,
                duration_s=float(c.duration / 1e6) if c.duration else 0.0,
                video_duration_s=v_length,
                audio_duration_s=a_length,
            )
    except MediaError:
        raise
    except Exception as exc:
        raise MediaError(f"{path}: not a playable video ({exc})") from exc
    return info


def remux_without_metadata(src: str | os.PathLike, dst: str | os.PathLike) -> None:
    """Copy the video and audio streams into a fresh MP4 with no metadata, index at the front."""
    import av

    with av.open(str(src)) as inp, av.open(str(dst), "w", format="mp4",
                                           options={"movflags": "+faststart", "fflags": "+bitexact"}) as out:
        out.metadata.clear()
        streams = {}
        for stream in (inp.streams.video[0], inp.streams.audio[0]):
            streams[stream.index] = out.add_stream_from_template(stream)
            streams[stream.index].metadata.clear()
        for packet in inp.demux(*[inp.streams[i] for i in streams]):
            if packet.dts is None:
                continue
            packet.stream = streams[packet.stream.index]
            out.mux(packet)


def read_video_frames(path: str | os.PathLike) -> np.ndarray:
    """Decode every frame of a video as RGB: (frames, h, w, 3) uint8."""
    import av

    try:
        with av.open(str(path)) as c:
            return np.stack([f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])])
    except Exception as exc:
        raise MediaError(f"{path}: not a readable video ({exc})") from exc


# ----------------------------------------------------------------------------------------------- files
class _atomic:
    """Context manager yielding a temporary path beside ``path``; renamed onto it only on success."""

    def __init__(self, path, suffix: str = ""):
        self.path = Path(path)
        self.suffix = suffix or self.path.suffix

    def __enter__(self) -> str:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part" + self.suffix, dir=self.path.parent)
        os.close(fd)
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            os.chmod(self.tmp, 0o666 & ~_umask())  # mkstemp makes 0600; the result is an ordinary file
            os.replace(self.tmp, self.path)
        else:
            try:
                os.unlink(self.tmp)
            except FileNotFoundError:
                pass
        return False


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_path(path: str | os.PathLike, suffix: str = "") -> _atomic:
    """Public form of the write-to-temporary-then-rename helper, for any writer (np.save, json, ...)."""
    return _atomic(path, suffix)
