"""The demo talker: ``python -m synthesis corpus build OUT``, a talking-face corpus with no download.

Per sentence: pronunciation and prosody (:mod:`synthesis.corpus.demo_talker.phonetics`) -> a VocalTractLab segment file ->
gestural score (with our own F0 tier) -> tract-parameter trajectories and 44.1 kHz audio -> the rendered
lower face (:mod:`synthesis.corpus.demo_talker.face`) -> the utterance folder of the corpus format (see
:mod:`synthesis.corpus`).

Every utterance is written into a hidden temporary folder and renamed into place when complete, so a
stopped build resumes with what is missing. Every random choice of utterance ``i`` comes from
``numpy.random.default_rng([seed, i])``, so the corpus does not depend on the number of workers.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from synthesis.corpus.demo_talker import face, phonetics
from synthesis.corpus import SPLITS, Phone, write_lab
from synthesis.media import atomic_path, frame_count, write_mp4, write_wav
from synthesis.workers import stop_on_sigterm, worker_results

FPS = 30
AUDIO_RATE = 44100  # VocalTractLab's rate, kept as it is
VTL_STEP = 110  # audio samples between two tract states in the motor file
NOISE_FLOOR = 3e-4  # sd of the seeded Gaussian noise floor (about -70 dB re full scale)
PEAK = 0.6  # audio peak after normalisation
BUILD_VERSION = 3  # bump when the output of a build changes for the same parameters
UTT_FILES = ("audio.wav", "video.mp4", "landmarks.npy", "phones.lab", "text.txt", "articulators.npz")


class BuildError(ValueError):
    """A build that cannot go ahead as asked; the message says why and what to do."""


@dataclass(frozen=True)
class Sentence:
    utt: str  # utterance id, from the sentence's line number in its source
    text: str


# --------------------------------------------------------------------------------------- sentences
def harvard_sentences() -> list[str]:
    """The 720 Harvard sentences in list order (package data)."""
    text = resources.files("synthesis").joinpath("data/harvard-sentences.txt").read_text()
    return [line.strip() for line in text.splitlines() if line.strip()]


def select_sentences(lines: list[str], *, source: str) -> list[Sentence]:
    """Sentences the talker can say, ids ``utt0001``.. by line number; warns about each one skipped."""
    out = []
    for n, line in enumerate(lines, 1):
        line = line.strip()
        if not line:
            continue
        try:
            phonetics.check_sayable(line)
        except phonetics.PhoneticsError as exc:
            warnings.warn(f"{source}:{n}: skipping sentence {line!r}: {exc}", stacklevel=2)
            continue
        out.append(Sentence(f"utt{n:04d}", line))
    if not out:
        raise BuildError(f"{source}: no sentence left that the demo talker can pronounce")
    return out


def split_of(utts: list[str], seed: int) -> dict[str, list[str]]:
    """The paper's split: val = test = min(100, round(N * 100 / 720)) (at least 1 each), the rest train."""
    n = len(utts)
    if n < 3:
        raise BuildError(f"a corpus needs at least 3 sentences (one each for train, val, test), got {n}")
    k = max(1, min(100, round(n * 100 / 720)))
    order = np.random.default_rng([seed, 720]).permutation(n)
    pick = lambda idx: sorted(utts[i] for i in idx)  # noqa: E731
    return {"train": pick(order[2 * k:]), "val": pick(order[:k]), "test": pick(order[k:2 * k])}


# --------------------------------------------------------------------------------------- synthesis
def _vtl():
    import vocaltractlab_cython as vtl

    return vtl


def tract_names() -> list[str]:
    return [p["name"] for p in _vtl().get_param_info("tract")]


def set_f0_tier(score: str, targets: list[tuple[float, float]]) -> str:
    """Replace the f0-gestures sequence of a gestural score (XML text) by ``targets`` (st, seconds)."""
    body = "".join(
        f'    <gesture value="{st:.6f}" slope="0.000000" duration_s="{d:.6f}" '
        f'time_constant_s="{phonetics.F0_TIME_CONSTANT_S:.6f}" neutral="0" />\n' for st, d in targets)
    new, n = re.subn(r'(<gesture_sequence type="f0-gestures" unit="st">\n).*?(\s*</gesture_sequence>)',
                     lambda m: m.group(1) + body + m.group(2).lstrip("\n"), score, count=1, flags=re.S)
    if n != 1:
        raise RuntimeError("gestural score without an f0-gestures tier")
    return new


def gestural_score(segs: list[phonetics.Segment], workdir: Path, f0=None) -> str:
    """VocalTractLab's gestural score (XML text) for ``segs``, with the F0 tier ``f0`` if given."""
    seg_path, ges_path = workdir / "utt.seg", workdir / "utt.ges"
    seg_path.write_text("\n".join(phonetics.segment_file_lines(segs)) + "\n")
    _vtl().phoneme_file_to_gesture_file(str(seg_path), str(ges_path))
    score = ges_path.read_text()
    if f0 is not None:
        score = set_f0_tier(score, f0)
        ges_path.write_text(score)
    return score


def read_motor_file(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(glottis (states, n_glottis), tract (states, 19)) from a VocalTractLab motor file."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    body = lines[2:]  # model name, number of states
    glottis = np.array([[float(x) for x in ln.split()] for ln in body[0::2]])
    tract = np.array([[float(x) for x in ln.split()] for ln in body[1::2]])
    return glottis, tract


def synthesise(segs, f0, workdir: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Audio (n,) float64 at AUDIO_RATE, glottis and tract states every VTL_STEP samples."""
    vtl = _vtl()
    gestural_score(segs, workdir, f0)
    ges = str(workdir / "utt.ges")
    vtl.gesture_file_to_motor_file(ges, str(workdir / "utt.mot"))
    glottis, tract = read_motor_file(workdir / "utt.mot")
    audio = vtl.gesture_file_to_audio(ges)
    return np.asarray(audio, np.float64), glottis, tract


def phones_of(segs: list[phonetics.Segment]) -> list[Phone]:
    out, t = [], 0.0
    for s in segs:
        out.append(Phone(t, t + s.duration, s.label))
        t += s.duration
    return out


def words_of_phones(phones: list[Phone], segs: list[phonetics.Segment], text: str) -> list[Phone]:
    """The word alignment (words.lab): each word spans its phones; sil and sp stay as they are."""
    words = [w for w, _ in phonetics.words_of(text)]
    out, last = [], None
    for p, s in zip(phones, segs):
        if s.word is not None and s.word == last:
            out[-1] = Phone(out[-1].start, p.end, out[-1].label)
        else:
            out.append(Phone(p.start, p.end, p.label if s.word is None else words[s.word]))
        last = s.word
    return out


def render(segs: list[phonetics.Segment], f0, workdir: Path) -> tuple[np.ndarray, list[Phone], dict, np.ndarray,
                                                                  np.ndarray, np.ndarray]:
    """The demo talker saying ``segs`` with the F0 tier ``f0``: its audio at AUDIO_RATE (as VocalTractLab
    gives it), its phones (covering the audio), and at FPS the tract and F0 trajectories, the rest posture's
    weight, the rendered frames and their landmarks (frames, points, 2)."""
    audio, glottis, tract = synthesise(segs, f0, workdir)
    duration = len(audio) / AUDIO_RATE
    phones = phones_of(segs)
    phones[-1] = Phone(phones[-1].start, duration, "sil")  # the labels cover the audio exactly
    n_frames = frame_count(duration, FPS)
    t_frame = np.arange(n_frames) / FPS  # frame k shows time k / fps (the models' convention)
    t_state = np.arange(len(tract)) * VTL_STEP / AUDIO_RATE
    traj = {n: np.interp(t_frame, t_state, tract[:, i]).astype(np.float32) for i, n in enumerate(tract_names())}
    traj["F0"] = np.interp(t_frame, t_state, glottis[:, 0]).astype(np.float32)  # Hz
    rest = face.rest_weight(phones, t_frame)
    frames, landmarks = face.render_frames(face.face_params(traj, rest))
    return audio, phones, traj, rest, frames, landmarks


def say_timed(phones: list[Phone], words: list[Phone], workdir: Path, *, seed: int = 0) -> np.ndarray:
    """The demo talker's landmarks (frames at FPS, points, 2) saying an alignment's words with its phones and
    their timing (:func:`phonetics.timed_segments`): the demo talker's own articulation of another talker's
    sentence, frame k at k / FPS s of that sentence."""
    segs = phonetics.timed_segments(phones, words)
    return render(segs, phonetics.f0_targets(segs, np.random.default_rng(seed)), workdir)[-1]


def make_utterance(sentence: Sentence, seed: int, dest: Path, workdir: Path) -> float:
    """Synthesise one utterance into the folder ``dest`` (created). Returns its audio duration, s."""
    rng = np.random.default_rng([seed, int(sentence.utt[3:])])
    segs = phonetics.segments_for(sentence.text, rng)
    f0 = phonetics.f0_targets(segs, rng)
    audio, phones, traj, rest, frames, landmarks = render(segs, f0, workdir)
    peak = float(np.abs(audio).max())
    audio = audio * (PEAK / peak if peak > 0 else 1.0) + rng.normal(0.0, NOISE_FLOOR, len(audio))

    dest.mkdir(parents=True)
    write_wav(dest / "audio.wav", audio, AUDIO_RATE)
    write_mp4(dest / "video.mp4", frames, fps=FPS, audio=audio.astype(np.float32), rate=AUDIO_RATE)
    np.save(dest / "landmarks.npy", landmarks.astype(np.float32))
    np.savez(dest / "articulators.npz", rest_weight=rest.astype(np.float32), **traj)
    write_lab(dest / "phones.lab", phones)
    write_lab(dest / "words.lab", words_of_phones(phones, segs, sentence.text))
    (dest / "text.txt").write_text(sentence.text + "\n")
    return len(audio) / AUDIO_RATE


# --------------------------------------------------------------------------------------- the build
_WORKDIR: Path | None = None


def _init_worker():
    global _WORKDIR
    _WORKDIR = Path(tempfile.mkdtemp(prefix="vtl-"))


def _build_one(job):
    sentence, seed, out = job
    out = Path(out)
    tmp = out / f".part-{sentence.utt}-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    t0 = time.process_time()
    try:
        duration = make_utterance(sentence, seed, tmp, _WORKDIR)
        os.replace(tmp, out / sentence.utt)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return sentence.utt, duration, time.process_time() - t0


def is_complete(utt_dir: Path) -> bool:
    return all((utt_dir / f).is_file() for f in UTT_FILES)


def build_parameters(sentences: list[Sentence], seed: int, source: str) -> dict:
    digest = hashlib.sha256("\n".join(f"{s.utt}\t{s.text}" for s in sentences).encode()).hexdigest()
    return {"talker": "demo (VocalTractLab JD3 + rendered lower face)", "version": BUILD_VERSION,
            "source": source, "sentences": len(sentences), "sentences_sha256": digest, "seed": seed,
            "vocaltractlab": _vtl().get_version(), "frame_size": face.SIZE}


def recorded_parameters(out: Path) -> dict | None:
    """The build parameters recorded in ``out``: corpus.json's "build" entry, or those of a build in progress."""
    for path, key in ((out / "corpus.json", "build"), (out / ".build.json", None)):
        if path.is_file():
            try:
                d = json.loads(path.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError):
                return None
            return (d.get(key) if key else d) if isinstance(d, dict) else None
    return None


def build_corpus(out, sentences: list[Sentence], *, seed: int = 0, workers: int | None = None,
                 force: bool = False, source: str = "harvard", progress: bool = True) -> dict:
    """Build (or resume) a corpus in ``out``; returns the corpus.json content.

    Raises :class:`BuildError` if ``out`` holds a build with other parameters and ``force`` is False.
    """
    from tqdm import tqdm

    out = Path(out)
    params = build_parameters(sentences, seed, source)
    marker = out / ".build.json"
    if out.exists() and any(out.iterdir()):
        old = recorded_parameters(out)
        if old is None:  # never delete what is not ours, --force or not
            raise BuildError(f"{out}: is not empty and holds no demo-talker build; choose another OUT")
        if old != params:
            if not force:
                raise BuildError(f"{out}: holds a corpus built with other parameters; choose another OUT or "
                                 "pass --force to rebuild it")
            for child in out.iterdir():
                shutil.rmtree(child) if child.is_dir() else child.unlink()
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(marker) as tmp:
        Path(tmp).write_text(json.dumps(params, indent=1))
    for stale in out.glob(".part-*"):
        shutil.rmtree(stale, ignore_errors=True)

    todo = [s for s in sentences if not is_complete(out / s.utt)]
    for s in todo:  # an incomplete folder (should not happen: folders are renamed when complete)
        if (out / s.utt).exists():
            shutil.rmtree(out / s.utt)
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    done_before = len(sentences) - len(todo)
    t0 = time.time()
    audio_s = cpu_s = 0.0
    bar = tqdm(total=len(sentences), initial=done_before, unit="utt", desc=f"building {out.name}",
               disable=not progress, smoothing=0.1)
    jobs = [(s, seed, str(out)) for s in todo]
    try:
        with worker_results(_build_one, jobs, workers=workers, initializer=_init_worker) as results:
            for _, d, c in results:
                audio_s += d
                cpu_s += c
                bar.update(1)
    finally:
        bar.close()
    wall = time.time() - t0

    meta = {
        "name": out.name,
        "fps": FPS,
        "audio_rate": AUDIO_RATE,
        "landmark_names": list(face.LANDMARK_NAMES),
        "split": split_of([s.utt for s in sentences], seed),
        "build": params,
    }
    with atomic_path(out / "corpus.json") as tmp:
        Path(tmp).write_text(json.dumps(meta, indent=1))
    marker.unlink(missing_ok=True)
    if todo:
        print(f"built {len(todo)} utterances ({done_before} already there) in {wall:.0f} s: {audio_s:.0f} s of "
              f"audio, {audio_s / max(cpu_s, 1e-9):.2f} audio s per CPU s", file=sys.stderr)
    return meta


def cmd_build(args) -> int:
    stop_on_sigterm()
    if args.text_file:
        path = Path(args.text_file)
        if not path.is_file():
            raise BuildError(f"{path}: no such text file")
        lines, source = path.read_text().splitlines(), str(path)
    else:
        lines, source = harvard_sentences(), "harvard"
        if args.sentences is not None:
            if not 1 <= args.sentences <= len(lines):
                raise BuildError(f"--sentences={args.sentences} must be between 1 and {len(lines)}")
            lines = lines[: args.sentences]
            source = f"harvard[:{args.sentences}]"
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = lambda m, *a, **k: print(f"warning: {m}", file=sys.stderr)
        sentences = select_sentences(lines, source=source)
    meta = build_corpus(args.out, sentences, seed=args.seed, workers=args.workers, force=args.force, source=source)
    n = {k: len(meta["split"][k]) for k in SPLITS}
    print(f"corpus {args.out}: {sum(n.values())} utterances (train {n['train']}, val {n['val']}, test {n['test']})")
    return 0
