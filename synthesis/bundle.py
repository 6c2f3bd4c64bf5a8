"""Study bundles for the perceptual test: GT and one clip per model for N test sentences, in a zip.

The bundle format is the contract with the site (``evaluation``), see DESIGN.md: ``manifest.json`` and
the MP4 clips it names, nothing else. All conditions, GT included, go through the same AAM renderer and
encoder, as in the paper, over the same recorded frames of the sentence (its head pose, eyes and
blinks), so that only the lower face's motion differs between them.

``--catch N`` adds N catch trials (format 2): GT clips no one would take for a recording (the sound
shifted half a second against the face, by padding and trimming samples so that both streams still
start and end together; or the face frozen while the sound plays), answer "Synthesised"; and only when
asked for (``catch_kinds`` with ``recording``, on a recorded corpus) the raw recording, answer "Real": its
mouth is sharper than any render's, GT's included, so a participant who has seen it learns to call every
render synthesised, which is not the paper's question (docs/study.md). Every clip's audio-visual lag is
estimated and written to ``SET.sync.csv`` beside the zip: the sound's lag behind the clip's mouth is the
sound's deliberate shift (a catch clip's) less the clip's mouth's lag behind the recording's
(:func:`motion_lag`), the recording itself being in sync; an ordinary clip beyond the ITU-R BT.1359
detectability thresholds refuses the bundle unless ``allow_offsets``. The sound's envelope against the
recording's mouth (:func:`estimate_lag`) is reported beside it, not judged: on a real face it misreads
one recorded clip in four (docs/study.md).

``paradigm`` other than the paper's "real-or-synthesised" writes format 3, naming it. Its catch trials answer
in its terms: in ACR / ACR-HR "Poor" or "Bad"; in A/B each catch clip comes with a ``versus`` clip, the
sentence's GT, which must be preferred to it. MUSHRA takes no catch trials but adds a low anchor condition,
``anchor``: the face frozen on its first frame while the sound plays (ITU-R BS.1534's anchors are clearly
worse versions of the reference).
"""
from __future__ import annotations

import csv
import json
import os
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from synthesis.corpus import Corpus, choose_sentences
from synthesis.media import atomic_path
from synthesis.workers import stop_on_sigterm, worker_results

REAL_CONDITION = "GT"
BUNDLE_FORMAT = 1  # 2 when the bundle has catch trials, 3 when it names a paradigm other than the paper's
PARADIGMS = ("real-or-synthesised", "ab", "acr", "acr-hr", "mushra")  # the site's evaluation.study.paradigms
ANCHOR_CONDITION = "anchor"  # MUSHRA's low anchor: the recording's first frame held while the sound plays
ACR_CATCH_ANSWER = ["Poor", "Bad"]  # the ratings a catch clip in ACR should get
CATCH_SHIFT_S = 0.5  # the shifted catch clip's sound comes this much after the face
# ITU-R BT.1359-1: sound more than 45 ms before or 125 ms after the picture is detectable
SOUND_EARLY_MS, SOUND_LATE_MS = 45.0, 125.0
MAX_LAG_S = 0.75  # the lags searched, either way
ENVELOPE_HOP_S = 0.005  # the sync estimate's time step
LIP_COMPONENTS = 2  # the ground truth's principal lip motions a clip's lips are timed on (see motion_lag)
# a clip's lips must follow the ground truth's at least this well to be timed against them (the models of
# the demo: 0.62 to 0.97, of GRID s1: 0.58 to 0.90; a 2-epoch network, barely off its training mean,
# lower and at any lag)
MIN_MOTION_CORRELATION = 0.5


class BundleRefused(ValueError):
    """A bundle not written; the message says which clips and why."""


# ------------------------------------------------------------------------------------------------ sync
def inner_lip_opening(aam, params: np.ndarray, landmark_names: list[str]) -> np.ndarray:
    """The inner-lip opening the parameters imply, px: (frames,) from (frames, n_params), on the AAM's shape
    of each frame (at the mean pose)."""
    return landmark_opening(aam.shape(params), landmark_names)


def landmark_opening(landmarks: np.ndarray, landmark_names: list[str]) -> np.ndarray:
    """Mean height of the landmarks named ``inner_lip_lower*`` less that of ``inner_lip_upper*``, px:
    (frames,) from (frames, points, 2)."""
    upper = [i for i, n in enumerate(landmark_names) if n.startswith("inner_lip_upper")]
    lower = [i for i, n in enumerate(landmark_names) if n.startswith("inner_lip_lower")]
    if not upper or not lower:
        raise ValueError(f"the corpus's landmark names have no inner_lip_upper* and inner_lip_lower* points "
                         f"(got {landmark_names[:6]}...): the A/V sync cannot be estimated")
    return landmarks[:, lower, 1].mean(axis=1) - landmarks[:, upper, 1].mean(axis=1)


def estimate_lag(audio: np.ndarray, rate: int, opening: np.ndarray, fps: float) -> tuple[float, float]:
    """The lag of the sound behind the mouth, by cross-correlating the audio envelope with the lip opening.

    Parameters
    ----------
    audio : np.ndarray [shape=(n,)], the clip's sound
    rate : int, Hz
    opening : np.ndarray [shape=(frames,)], inner-lip opening per video frame (frame k at k / fps)
    fps : float, video frames per second

    Returns
    -------
    (lag_ms, correlation) : lag_ms > 0 when the sound comes after the mouth (late), < 0 when early; the
    correlation at the peak. (nan, nan) when the mouth does not move or the clip is silent.

    The envelope is the RMS of the sound over 20 ms windows every 5 ms; the opening is linearly
    interpolated onto the same grid (:func:`signal_lag`). (Measured on the demo talker's sentences with
    their sound shifted by known amounts: a linear envelope with a correlation per lag recovers 0, +-100,
    200 and 500 ms within 35 ms in all but one of 60 cases; a dB envelope or one z-scoring for all lags
    let the clips' silent ends pull the estimate towards 0.)
    """
    from synthesis.media import mono

    audio = mono(audio).astype(np.float64)
    hop, win = int(round(ENVELOPE_HOP_S * rate)), int(round(0.02 * rate))
    n = (len(audio) - win) // hop + 1
    if n < 10:
        return float("nan"), float("nan")
    frames = np.lib.stride_tricks.sliding_window_view(audio, win)[::hop][:n]
    envelope = np.sqrt(np.mean(frames ** 2, axis=1))
    t = (np.arange(n) * hop + win / 2) / rate  # s, window centres
    return signal_lag(envelope, np.interp(t, np.arange(len(opening)) / fps, opening))


def lip_shape(aam, params: np.ndarray, landmark_names: list[str]) -> np.ndarray:
    """The lip landmarks (every point whose name has ``lip``) the parameters imply, on the AAM's shape of
    each frame (at the mean pose): (frames, 2 x lip points) from (frames, n_params)."""
    lips = [i for i, n in enumerate(landmark_names) if "lip" in n]
    if not lips:
        raise ValueError(f"the corpus's landmark names have no lip points (got {landmark_names[:6]}...): "
                         "the A/V sync cannot be estimated")
    return aam.shape(params)[:, lips, :].reshape(len(params), -1)


def motion_lag(shape: np.ndarray, reference: np.ndarray, fps: float) -> tuple[float, float]:
    """How much later the lips of ``shape`` move than those of ``reference`` (both (frames, k), or (frames,)
    for one signal, at ``fps``), ms, and the correlation at the peak.

    Both are projected on the reference's first ``LIP_COMPONENTS`` principal motions (its SVD), each
    component put on a 5 ms grid, and matched by :func:`signal_lag` with ``whole=True`` (a mouth that
    barely moves would otherwise match the truth's at some large lag over a short overlap), the
    correlation averaged over the components. Why two: on the 90-sentence demo, the inner-lip opening
    alone left 8 of its 12 SW-DNN clips too loosely matched to be timed (r 0.25 to 0.48), as would the
    first component alone, there a slow drift no model predicts; on GRID s1 the third component is one
    the models miss (5 of 40 model clips untimed with three). With two, every model clip of both bundles is timed
    (the demo's 24 at r 0.62 to 0.97, within 13 ms; GRID's 40 at 0.58 to 0.90, within 76 ms), and each
    one delayed by 300 ms (320 at GRID's 25 fps) is found at 239 to 359 ms and refused.
    """
    shape, reference = np.asarray(shape, np.float64), np.asarray(reference, np.float64)
    shape, reference = (x[:, None] if x.ndim == 1 else x for x in (shape, reference))
    if len(shape) < 2 or len(reference) < 2:
        return float("nan"), float("nan")
    mean = reference.mean(axis=0)
    _, _, vt = np.linalg.svd(reference - mean, full_matrices=False)
    basis = vt[:LIP_COMPONENTS].T
    t = np.arange(0, len(reference) / fps, ENVELOPE_HOP_S)

    def on_grid(x):
        components = (x - mean) @ basis
        return np.stack([np.interp(t, np.arange(len(x)) / fps, c) for c in components.T], axis=1)

    return signal_lag(on_grid(shape), on_grid(reference), whole=True)


def signal_lag(x: np.ndarray, y: np.ndarray, *, whole: bool = False) -> tuple[float, float]:
    """The lag D (ms) that best fits x(t) = y(t - D), both on the 5 ms grid, and the correlation there.

    For each lag of +-0.75 s the Pearson correlation of the overlap, or with ``whole`` the products of the
    overlap summed over the whole length (means and SDs of the whole signals), which shrinks the
    correlation of short overlaps; the peak refined by a parabola through its neighbours. With ``whole``,
    x and y may be (n, channels): the correlations are averaged over the channels in which y moves, a
    channel in which x is still counting as 0. (nan, nan) when x or y does not move at all.
    """
    n = min(len(x), len(y))
    x, y = np.asarray(x[:n], np.float64), np.asarray(y[:n], np.float64)
    if x.ndim == 1:
        x, y = x[:, None], y[:, None]
    elif not whole:
        raise ValueError("signal_lag: several channels need whole=True")
    if n < 10:
        return float("nan"), float("nan")
    sx, sy = x.std(axis=0), y.std(axis=0)
    x, y, sx, sy = x[:, sy > 1e-9], y[:, sy > 1e-9], sx[sy > 1e-9], sy[sy > 1e-9]
    if not (sx > 1e-9).any():
        return float("nan"), float("nan")
    max_lag = min(int(MAX_LAG_S / ENVELOPE_HOP_S), n // 2)
    lags = np.arange(-max_lag, max_lag + 1)

    if whole:
        x = np.where(sx > 1e-9, (x - x.mean(axis=0)) / np.where(sx > 1e-9, sx, 1.0), 0.0)
        y = (y - y.mean(axis=0)) / sy
    else:
        x, y = x[:, 0], y[:, 0]

    def pearson(a, b):
        if whole:
            return float(np.sum(a * b) / (n * a.shape[1]))
        a, b = a - a.mean(), b - b.mean()
        den = np.sqrt((a @ a) * (b @ b))
        return float(a @ b / den) if den > 0 else -1.0

    corr = np.array([pearson(x[k:], y[: n - k]) if k >= 0 else pearson(x[: n + k], y[-k:]) for k in lags])
    i = int(np.argmax(corr))
    shift = 0.0
    if 0 < i < len(corr) - 1:
        den = corr[i - 1] - 2 * corr[i] + corr[i + 1]
        shift = 0.5 * (corr[i - 1] - corr[i + 1]) / den if den < 0 else 0.0
    return float((lags[i] + shift) * ENVELOPE_HOP_S * 1000), float(corr[i])


def sync_verdict(lag_ms: float) -> str:
    """"ok" within the ITU-R BT.1359 thresholds, else "sound early" / "sound late"; "unknown" for nan."""
    if not np.isfinite(lag_ms):
        return "unknown"
    if lag_ms < -SOUND_EARLY_MS:
        return "sound early"
    if lag_ms > SOUND_LATE_MS:
        return "sound late"
    return "ok"


# ----------------------------------------------------------------------------------------------- catch
def shift_sound(audio: np.ndarray, rate: int, seconds: float) -> np.ndarray:
    """The sound ``seconds`` later, padded with silence at the start and trimmed at the end: same length."""
    k = min(len(audio), int(round(seconds * rate)))
    return np.concatenate([np.zeros((k, *audio.shape[1:]), audio.dtype), audio[: len(audio) - k]])


CATCH_KINDS = ("shifted", "frozen", "recording")
DEFAULT_CATCH_KINDS = ("shifted", "frozen")


def catch_kinds(corpus: Corpus, n: int, kinds=DEFAULT_CATCH_KINDS) -> list[str]:
    """The kinds of ``n`` catch clips, taken from ``kinds`` in turn ("shifted", "frozen", "recording"; the
    recording only for a recorded corpus, which has one)."""
    kinds = list(dict.fromkeys(kinds))
    bad = [k for k in kinds if k not in CATCH_KINDS]
    if bad or not kinds:
        raise ValueError(f"--catch-kinds {','.join(kinds)}: expected some of {', '.join(CATCH_KINDS)}")
    if "recording" in kinds and str(corpus.meta.get("build", {}).get("talker", "")).startswith("demo"):
        raise ValueError(f"--catch-kinds recording: {corpus.root} is the demo talker's, which has no recording "
                         "but its own render")
    return [kinds[i % len(kinds)] for i in range(n)]


_AAM = None


def _init_worker(aam_path: str) -> None:
    global _AAM
    from synthesis.features.aam import AAM

    _AAM = AAM.load(aam_path)


def _render_job(job: tuple[str, str, str, int, str, str, bool, bool]) -> str:
    """(params .npy or video .mp4, audio .wav, out .mp4, fps, corpus root, utterance, first frame only, copy)
    -> out; runs in a worker holding the AAM.

    Parameters are rendered by the AAM over the utterance's recorded frames at their head poses (over its
    first frame only for a frozen face); a video (a recording, for a catch clip) is re-encoded as is, so
    that every clip has the same encoder settings; ``copy``: an outside system's finished clip, checked
    and taken as it is (:func:`outside_clips`).
    """
    import shutil

    from synthesis.media import read_audio, read_video_frames, write_mp4
    from synthesis.render import recorded_frames, render_clip

    source, audio_path, out_path, fps, root, utt, first_only, copy = job
    if copy:
        shutil.copyfile(source, out_path)
        return out_path
    audio, rate = read_audio(audio_path)
    if source.endswith(".npy"):
        frames, landmarks, reference = recorded_frames(Corpus(root), utt)
        if first_only:
            frames, landmarks = frames[:1], landmarks[:1]
        render_clip(_AAM, np.load(source), audio, rate, out_path, fps=fps, frames=frames, landmarks=landmarks,
                    reference=reference)
    else:
        write_mp4(out_path, read_video_frames(source), fps=fps, audio=audio, rate=rate)
    return out_path


def outside_clips(corpus: Corpus, outside: list, utts: list[str], aam, tmp: Path, *, scale: bool = False,
                  workers: int = 1) -> dict[str, dict[str, tuple[np.ndarray, Path | None]]]:
    """Every outside condition's face for each chosen utterance: ``{name: {utt: (params, clip)}}``. Parameters
    are given (``params``) or fitted to the landmarks (``landmarks``: :class:`~synthesis.objective.outside.ShapeFit`;
    ``clips``: the clip's tracked landmarks, for the sync check); ``clip`` is the finished file to put in the
    bundle (``clips`` only): the clip itself where it is already the study's H.264 yuv420p + AAC at the
    corpus's rate and size, else re-encoded into ``tmp``. A clip must have one frame per recorded frame
    (within one), and the sentence's own sound. Every problem of every condition is collected and the
    bundle refused with them all."""
    from synthesis.media import MediaError, probe_mp4, write_mp4
    from synthesis.objective import outside as o_
    from synthesis.objective.evaluate import corpus_frame_size
    from synthesis.render import sentence_reference

    if not outside:
        return {}
    fit = o_.ShapeFit().fit(corpus, aam) if any(o.kind != "params" for o in outside) else None
    size, out, problems = corpus_frame_size(corpus), {}, []
    frames = {u: len(corpus.visual(u)) for u in utts}  # each clip's frame count, the recording's
    for o in outside:
        try:
            files = o_.utterance_files(o, utts)
            per = {}
            if o.kind == "params":
                per = {u: (o_.read_params(files[u], aam=aam, n_frames=frames[u]), None) for u in utts}
            elif o.kind == "landmarks":
                for u in utts:
                    reference = sentence_reference(corpus, u)
                    lm = o_.read_landmarks(files[u], aam=aam, tracked=o_.fit_length(corpus.landmarks(u), frames[u]),
                                           size=size, reference=reference)
                    per[u] = (fit.params(aam, lm, reference), None)
            elif o.kind == "clips":
                tracked = o_.track_videos(files, fps=corpus.fps, frames=frames, size=size, scale=scale,
                                          workers=workers, desc=f"track {o.name}")
                for u in utts:
                    video = o_.read_video(files[u], fps=corpus.fps, n_frames=frames[u], size=size, scale=scale)
                    audio, rate = corpus.audio(u)
                    r = o_.sound_match(video.audio, video.rate, audio, rate)
                    if r < o_.SAME_SOUND_R:
                        raise o_.OutsideError(f"{files[u]}: its sound is not {u}'s (envelope correlation {r:.2f} at "
                                              f"best, {o_.SAME_SOUND_R} needed): a clip must carry its sentence's sound")
                    try:
                        info = probe_mp4(files[u])
                        as_is = (files[u].suffix == ".mp4" and info.video_codec == "h264" and info.pix_fmt == "yuv420p"
                                 and info.audio_codec == "aac" and not video.notes
                                 and abs(info.frames - frames[u]) <= o_.FRAME_TOLERANCE)
                    except MediaError:
                        as_is = False
                    ready = files[u]
                    if not as_is:
                        ready = tmp / f"outside-{_safe_name(o.name)}-{u}.mp4"
                        write_mp4(ready, video.frames, fps=corpus.fps, audio=video.audio, rate=video.rate)
                    per[u] = (fit.params(aam, tracked[u], sentence_reference(corpus, u)), ready)
            else:
                raise o_.OutsideError(f"{o.name}: bundle takes --params, --landmarks and --clips, not --{o.kind}")
            out[o.name] = per
        except o_.OutsideError as exc:
            problems.append(str(exc))
    if problems:
        raise BundleRefused(f"not written: {len(problems)} outside condition(s) refused: " + "; ".join(problems))
    return out


def _safe_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


SYNC_COLUMNS = ["clip", "sentence", "condition", "lag_ms", "sound_vs_gt_ms", "motion_vs_gt_ms", "correlation",
                "verdict", "checked", "judge_offset_ms", "lse_c", "lse_d"]


def judge_clips(judge, report: list[dict], folder: Path) -> None:
    """Time each rendered clip of ``report`` (in ``folder``) with the sync judge: its offset (ms, > 0: the
    sound is late), LSE-C and LSE-D into the report, and its verdict in place of the motion lag's. A clip
    the judge cannot score (too short, no face found) keeps an "unknown" verdict."""
    from tqdm import tqdm

    from synthesis.judge import JudgeError

    for r in tqdm(report, desc="judge", unit="clip"):
        try:
            score = judge.offset_video(folder / r["clip"])
        except JudgeError as exc:
            print(f"judge: {exc}", file=sys.stderr)
            r.update(judge_offset_ms=float("nan"), lse_c=float("nan"), lse_d=float("nan"), verdict="unknown")
            continue
        r.update(judge_offset_ms=score.offset_ms, lse_c=score.confidence, lse_d=score.distance,
                 verdict=sync_verdict(score.offset_ms))


def make_bundle(corpus: Corpus, named_models: list[tuple[str | None, str]], out: Path, *,
                sentences: int = 20, seed: int = 0, workers: int | None = None, force: bool = False,
                catch: int = 0, kinds: tuple[str, ...] = DEFAULT_CATCH_KINDS, allow_offsets: bool = False,
                paradigm: str = "real-or-synthesised", outside: list | None = None, scale_videos: bool = False,
                judge=None) -> dict:
    """Predict, check the sync, render and zip. Returns the manifest.

    ``outside``: other systems' conditions (:mod:`synthesis.objective.outside`: ``params``, ``landmarks``
    or ``clips``), checked for every chosen sentence before anything is rendered (:func:`outside_clips`);
    any problem refuses the bundle (:class:`BundleRefused`, every problem named) and writes nothing.

    ``judge`` (a :class:`synthesis.judge.Judge`): every rendered clip is timed by it (its tracked lips against
    its sound), and its verdict decides instead of the motion lag; catch clips are timed and reported,
    never refused. ``SET.sync.csv``'s ``judge_offset_ms``, ``lse_c`` and ``lse_d`` are its.

    Writes ``out`` (the zip) and ``SET.sync.csv`` beside it. A refused bundle (:class:`BundleRefused`)
    leaves only the sync report, which says why; any other failure leaves nothing at ``out``.
    """
    from tqdm import tqdm

    from synthesis.features.aam import AAM
    from synthesis.media import write_wav
    from synthesis.models import load_models_for

    out = Path(out)
    sync_path = sync_report_path(out)
    for path in (out, sync_path):
        if path.exists() and not force:
            raise ValueError(f"{path}: already exists (use --force to replace it)")
    if catch < 0:
        raise ValueError(f"--catch={catch} must be 0 or more")
    if paradigm not in PARADIGMS:
        raise ValueError(f"--paradigm {paradigm}: expected one of {', '.join(PARADIGMS)}")
    if paradigm == "mushra" and catch:
        raise ValueError("--paradigm mushra takes no --catch: its hidden reference screens the participants "
                         "(ITU-R BS.1534), and the bundle adds the low anchor itself")
    if paradigm != "real-or-synthesised" and catch and "recording" in kinds:
        raise ValueError(f"--catch-kinds recording: the raw recording's right answer is 'Real', which only the "
                         f"real-or-synthesised test asks; --paradigm {paradigm} takes shifted and frozen catch clips")
    catch_plan = catch_kinds(corpus, catch, kinds)
    from synthesis.objective.outside import RESERVED

    outside = outside or []
    models = load_models_for(corpus.aam_path, named_models,
                             taken=(*RESERVED, *(o.name for o in outside)))
    conditions = ([REAL_CONDITION, *models, *(o.name for o in outside)]
                  + ([ANCHOR_CONDITION] if paradigm == "mushra" else []))
    if len(conditions) < 2:
        raise ValueError("nothing to compare with GT: give --model, --params, --landmarks or --clips")
    utts = choose_sentences(corpus, sentences, seed)
    ids = {u: f"test-{i:03d}" for i, u in enumerate(utts, 1)}
    aam, names = AAM.load(corpus.aam_path), list(corpus.meta["landmark_names"])
    if judge is not None:
        judge.check_aam(aam, f"--judge for {corpus.root}")

    with tempfile.TemporaryDirectory(prefix=".bundle-", dir=out.parent if out.parent.exists() else None) as tmp:
        tmp = Path(tmp)
        (tmp / "clips").mkdir()
        jobs, report = [], []

        truths, sounds = {}, {}  # per sentence and per sound: shared by every clip of the sentence

        def add(source, audio, rate, audio_path, clip, sentence, condition, face, checked=True, *,
                over: str, first_only: bool = False, sound_shift_ms: float = 0.0, copy: bool = False):
            """Queue a clip's render and estimate its sync: the sound's deliberate shift less the lag of the
            clip's lips (``face``, parameters) behind the recording's (utterance ``over``), which the
            motions' correlation measures precisely even for a synthetic mouth that moves too little for
            the sound to time it. The sound's envelope against the recording's mouth is reported, not
            judged."""
            if isinstance(source, np.ndarray):
                np.save(tmp / f"{Path(clip).stem}.npy", np.asarray(source, dtype=np.float32))
                source = tmp / f"{Path(clip).stem}.npy"
            jobs.append((str(source), str(audio_path), str(tmp / clip), corpus.fps, str(corpus.root), over, first_only,
                         copy))
            if over not in truths:
                gt = corpus.visual(over)
                truths[over] = inner_lip_opening(aam, gt, names), lip_shape(aam, gt, names)
            opening, lips = truths[over]
            if str(audio_path) not in sounds:
                sounds[str(audio_path)] = estimate_lag(audio, rate, opening, corpus.fps)[0]
            sound = sounds[str(audio_path)]
            motion, r = motion_lag(lip_shape(aam, face, names), lips, corpus.fps)
            lag = sound_shift_ms - motion if r >= MIN_MOTION_CORRELATION else float("nan")  # nan: "unknown"
            report.append({"clip": clip, "sentence": sentence, "condition": condition, "lag_ms": lag,
                           "sound_vs_gt_ms": sound, "motion_vs_gt_ms": motion, "correlation": r,
                           "verdict": sync_verdict(lag), "checked": "yes" if checked else "exempt (catch)"})

        given = outside_clips(corpus, outside, utts, aam, tmp, scale=scale_videos, workers=workers or 1)
        for utt in tqdm(utts, desc="predict", unit="sentence"):
            audio, rate = corpus.audio(utt)
            params = {REAL_CONDITION: corpus.visual(utt)}
            for name, model in models.items():
                params[name] = model.predict(audio, rate)
            for name, p in params.items():
                add(p, audio, rate, corpus.path(utt, "audio.wav"), f"clips/{ids[utt]}-{name}.mp4", ids[utt], name,
                    p, over=utt)
            for name, per in given.items():  # other systems': parameters (given or fitted), or a finished clip
                face, ready = per[utt]
                add(ready if ready is not None else face, audio, rate, corpus.path(utt, "audio.wav"),
                    f"clips/{ids[utt]}-{name}.mp4", ids[utt], name, face, over=utt, copy=ready is not None)
            if paradigm == "mushra":  # the anchor: no motion to time, exempt like a catch clip
                frozen = np.repeat(params[REAL_CONDITION][:1], len(params[REAL_CONDITION]), axis=0)
                add(frozen, audio, rate, corpus.path(utt, "audio.wav"), f"clips/{ids[utt]}-{ANCHOR_CONDITION}.mp4",
                    ids[utt], ANCHOR_CONDITION, frozen, checked=False, over=utt, first_only=True)
        catch_trials = []
        for i, kind in enumerate(catch_plan):
            utt, key = utts[i % len(utts)], f"catch-{i + 1:02d}"
            audio, rate = corpus.audio(utt)
            gt, clip, audio_path = corpus.visual(utt), f"clips/{key}.mp4", corpus.path(utt, "audio.wav")
            if kind == "shifted":  # the face of the recording, its sound half a second late
                audio = shift_sound(audio, rate, CATCH_SHIFT_S)
                audio_path = tmp / f"{key}.wav"
                write_wav(audio_path, audio, rate)
                source = face = gt
            elif kind == "frozen":  # the first frame held while the sound plays
                source = face = np.repeat(gt[:1], len(gt), axis=0)
            else:  # the raw recording, whose face the ground truth's parameters encode
                source, face = corpus.path(utt, "video.mp4"), gt
            add(source, audio, rate, audio_path, clip, key, f"catch ({kind})", face, checked=False,
                over=utt, first_only=kind == "frozen", sound_shift_ms=1000 * CATCH_SHIFT_S if kind == "shifted" else 0)
            if paradigm == "ab":  # the sentence's GT beside it, to be preferred
                versus = f"clips/{key}-versus.mp4"
                add(gt, *corpus.audio(utt), corpus.path(utt, "audio.wav"), versus, key, "catch (versus)", gt,
                    checked=False, over=utt)
                catch_trials.append({"id": key, "clip": clip, "versus": versus})
            elif paradigm in ("acr", "acr-hr"):
                catch_trials.append({"id": key, "clip": clip, "answer": ACR_CATCH_ANSWER})
            else:
                catch_trials.append({"id": key, "clip": clip,
                                     "answer": "Real" if kind == "recording" else "Synthesised"})

        def refuse_offsets(key: str, by: str) -> None:
            flagged = [r for r in report if r["checked"] == "yes" and r["verdict"] in ("sound early", "sound late")]
            write_sync_report(sync_path, report)
            if flagged and not allow_offsets:
                listed = ", ".join(f"{r['clip']} ({r[key]:+.0f} ms, {r['verdict']})" for r in flagged[:8])
                raise BundleRefused(
                    f"{out}: not written: {len(flagged)} clip(s) beyond the ITU-R BT.1359 thresholds (sound more "
                    f"than {SOUND_EARLY_MS:.0f} ms early or {SOUND_LATE_MS:.0f} ms late, {by}): {listed}; the "
                    f"estimates are in {sync_path}; --allow-offsets writes the bundle anyway")

        if judge is None:  # the lips' lag behind the recording's decides, before anything is rendered
            refuse_offsets("lag_ms", "by the motion lag")

        with worker_results(_render_job, jobs, workers=workers or os.cpu_count() or 1, initializer=_init_worker,
                            initargs=(str(corpus.aam_path),)) as rendered:
            for _ in tqdm(rendered, total=len(jobs), desc="render", unit="clip"):
                pass
        if judge is not None:  # the judge times every finished clip, catch clips and recordings too
            judge_clips(judge, report, tmp)
            refuse_offsets("judge_offset_ms", "by the sync judge")
        manifest = {
            "format": 3 if paradigm != "real-or-synthesised" else 2 if catch_trials else BUNDLE_FORMAT,
            **({"paradigm": paradigm} if paradigm != "real-or-synthesised" else {}),
            "name": f"{corpus.name}, test sentences",
            "conditions": conditions,
            "real_condition": REAL_CONDITION,
            "sentences": [{"id": ids[u], "text": corpus.text(u),
                           "clips": {c: f"clips/{ids[u]}-{c}.mp4" for c in conditions}} for u in utts],
        }
        if catch_trials:
            manifest["catch_trials"] = catch_trials
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out) as part:
            with zipfile.ZipFile(part, "w") as z:
                z.writestr("manifest.json", json.dumps(manifest, indent=2))
                for r in report:
                    z.write(tmp / r["clip"], r["clip"], compress_type=zipfile.ZIP_STORED)  # MP4 does not deflate
    return manifest


def sync_report_path(out: Path) -> Path:
    """``SET.sync.csv`` beside ``SET.zip``."""
    return out.with_name(out.name.removesuffix(".zip") + ".sync.csv")


def write_sync_report(path: Path, report: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, SYNC_COLUMNS, lineterminator="\n", restval="")
        writer.writeheader()
        for r in report:
            writer.writerow({k: (f"{v:.3f}" if k in ("correlation", "lse_c", "lse_d") else f"{v:.1f}") if isinstance(v, float) and
                             np.isfinite(v) else "" if isinstance(v, float) else v for k, v in r.items()})


def cmd_bundle(args) -> int:
    from synthesis.models import parse_named_models
    from synthesis.judge import Judge
    from synthesis.objective.outside import parse_outside

    stop_on_sigterm()

    out = Path(args.out)
    outside = parse_outside({"params": args.params, "landmarks": args.landmarks, "clips": args.clips})
    manifest = make_bundle(Corpus(args.corpus), parse_named_models(args.model), out, sentences=args.sentences,
                           outside=outside, scale_videos=args.scale_videos,
                           judge=Judge.load(args.judge) if args.judge else None,
                           seed=args.seed, workers=args.workers, force=args.force, catch=args.catch,
                           kinds=tuple(args.catch_kinds.split(",")), allow_offsets=args.allow_offsets,
                           paradigm=args.paradigm)
    n = len(manifest["sentences"])
    catch = len(manifest.get("catch_trials", []))
    rows = list(csv.DictReader(open(sync_report_path(out))))
    untimed = [r["clip"] for r in rows if r["checked"] == "yes" and not r["lag_ms"]]
    envelope = [r["sentence"] for r in rows if r["condition"] == REAL_CONDITION and r["sound_vs_gt_ms"]
                and sync_verdict(float(r["sound_vs_gt_ms"])) != "ok"]
    if envelope:
        print(f"note: the sound's envelope against the recorded mouth reads {len(envelope)} of {n} recordings beyond "
              f"the thresholds ({', '.join(envelope[:5])}): reported in sound_vs_gt_ms, not judged; on a real face "
              f"it misreads about one in four (docs/study.md)", file=sys.stderr)
    if untimed:
        print(f"warning: {len(untimed)} clip(s) not timed, their mouth following the ground truth's with a "
              f"correlation under {MIN_MOTION_CORRELATION}: {', '.join(untimed[:5])}", file=sys.stderr)
    print(f"{args.out}: {n} sentences x {len(manifest['conditions'])} conditions "
          f"({', '.join(manifest['conditions'])}) = {n * len(manifest['conditions'])} clips"
          + (f", {catch} catch trials" if catch else "") + f"; paradigm {args.paradigm}"
          + f"; A/V sync estimates in {sync_report_path(out)}")
    return 0
