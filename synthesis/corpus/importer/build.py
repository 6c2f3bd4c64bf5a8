"""``python -m synthesis corpus import SRC OUT``: a folder of recordings of one talker in, a corpus out.

Per recording (:func:`import_one`): decode sound and picture onto one time line
(:mod:`synthesis.corpus.importer.recordings`), read the transcript or spell a GRID name
(:mod:`synthesis.corpus.importer.transcripts`), force-align phones and words with PocketSphinx
(:mod:`synthesis.corpus.importer.align`), track the face with dlib (:mod:`synthesis.corpus.importer.landmarks`), and
write the utterance folder of the corpus format: ``audio.wav``, ``video.mp4`` (the recording's own
pixels and size, re-encoded H.264 + AAC), ``landmarks.npy``, ``phones.lab``, ``words.lab``,
``text.txt``.

As in the demo talker's build, each utterance is written into a hidden folder and renamed into place
when complete, so a stopped import resumes with what is missing. A recording that cannot be imported
is reported as ``FILE: reason`` and skipped; the others go on. ``--shard K/N`` imports the K-th of N
parts of the sorted stems and writes only utterances, so N jobs of a cluster's job array can share the
work; a run without ``--shard`` imports whatever is still missing, then writes ``corpus.json`` (with
the train/val/test split) and ``import_report.json`` (every recording refused and why, every note).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from synthesis.corpus import SPLITS, fps_to_json, write_lab
from synthesis.corpus.importer.recordings import (
    Recording,
    RecordingError,
    decode,
    find_recordings,
)
from synthesis.media import atomic_path, write_mp4, write_wav
from synthesis.workers import stop_on_sigterm, worker_results

IMPORT_VERSION = 3  # bump when the output of an import changes for the same input and options
UTT_FILES = ("audio.wav", "video.mp4", "landmarks.npy", "phones.lab", "words.lab", "text.txt")
MARKER = ".import.json"  # the parameters of an import in progress (corpus.json's "build" when done)
REPORT = "import_report.json"


class ImportError_(ValueError):
    """An import that cannot go ahead as asked (OUT holds something else, a bad --shard); says why."""


# ------------------------------------------------------------------------------------ one recording
_WORKER: dict = {}


def _init_worker(lexicon: dict[str, str], keep_word_times: bool) -> None:
    from synthesis.corpus.importer.align import Aligner
    from synthesis.corpus.importer.landmarks import Tracker

    _WORKER.update(aligner=Aligner(lexicon), tracker=Tracker(), keep_word_times=keep_word_times)


def import_one(rec: Recording, dest: Path, *, aligner, tracker, keep_word_times: bool) -> dict:
    """Import one recording into the folder ``dest`` (created). Returns {"duration_s", "notes"}.

    Raises a ValueError whose message is ``FILE: reason`` if the recording cannot be imported.
    """
    from synthesis.corpus.importer.landmarks import close_pressed_lips
    from synthesis.media import read_video_frames
    from synthesis.corpus.importer.transcripts import (
        Transcript,
        grid_sentence,
        read_transcript,
    )

    if rec.transcript is not None:
        transcript = read_transcript(rec.transcript)
        where = rec.transcript
    else:
        words = grid_sentence(rec.stem)
        if words is None:
            raise RecordingError(f"{rec.video}: no transcript (no {rec.stem}.txt, .align, .TextGrid or .lab "
                                 "beside it, and the name is not a GRID sentence)")
        transcript, where = Transcript(words, None, " ".join(words)), rec.video
    aligner.check_words(transcript.words, where)  # before the costly steps
    media = decode(rec)
    times = transcript.times if keep_word_times else None
    if keep_word_times and times is None:
        raise RecordingError(f"{where}: --keep-word-times needs a word alignment (.align, .TextGrid or .lab), "
                             "not a plain sentence")
    phones, words = aligner.align(media.audio, media.rate, transcript.words, where=where, times=times)
    landmarks, notes = tracker.track(media.frames, float(media.fps), where=rec.video)

    frames = media.frames
    if frames.shape[1] % 2 or frames.shape[2] % 2:  # yuv420p needs even sizes: repeat the last row/column
        frames = np.pad(frames, ((0, 0), (0, frames.shape[1] % 2), (0, frames.shape[2] % 2), (0, 0)), mode="edge")
        notes.append("odd frame size: the last row or column repeated once in video.mp4")
    dest.mkdir(parents=True)
    write_wav(dest / "audio.wav", media.audio, media.rate)
    write_mp4(dest / "video.mp4", frames, fps=media.fps, audio=media.audio, rate=media.rate)
    # closures are read off the corpus's own frames, which the AAM will be built from
    landmarks = close_pressed_lips(read_video_frames(dest / "video.mp4")[: len(landmarks)], landmarks)
    np.save(dest / "landmarks.npy", landmarks)
    write_lab(dest / "phones.lab", phones)
    write_lab(dest / "words.lab", words)
    (dest / "text.txt").write_text(transcript.text + "\n")
    return {"duration_s": len(media.audio) / media.rate, "notes": media.notes + notes,
            "fps": fps_to_json(media.fps), "audio_rate": media.rate}


def _import_job(job) -> tuple[str, dict | None, str | None]:
    """(stem, result or None, ``FILE: reason`` or None), in a worker."""
    rec, out = job
    out = Path(out)
    tmp = out / f".part-{rec.stem}-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        result = import_one(rec, tmp, aligner=_WORKER["aligner"], tracker=_WORKER["tracker"],
                            keep_word_times=_WORKER["keep_word_times"])
        (tmp / ".import.json").write_text(json.dumps(result))
        os.replace(tmp, out / rec.stem)
        return rec.stem, result, None
    except ValueError as exc:  # every bad-input error of the importer: FILE: reason
        shutil.rmtree(tmp, ignore_errors=True)
        return rec.stem, None, str(exc)
    except Exception as exc:  # a library failing on this recording must not stop the others
        shutil.rmtree(tmp, ignore_errors=True)
        return rec.stem, None, f"{rec.video}: failed ({type(exc).__name__}: {exc})"
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# ------------------------------------------------------------------------------------ the import
def is_complete(utt_dir: Path) -> bool:
    return all((utt_dir / f).is_file() for f in UTT_FILES + (".import.json",))


def tool_versions() -> dict[str, str]:
    from importlib.metadata import version

    import av

    out = {name: version(name) for name in ("pocketsphinx", "silero-vad", "dlib-bin", "face-recognition-models", "av")}
    out["ffmpeg"] = ".".join(str(v) for v in av.library_versions.get("libavcodec", ()))  # libavcodec
    return out


def import_parameters(src: Path, keep_word_times: bool, lexicon_path: str | None) -> dict:
    from synthesis.corpus.importer import align, landmarks, vad

    lex = Path(lexicon_path).read_bytes() if lexicon_path else b""
    return {"talker": "imported recordings", "version": IMPORT_VERSION, "source": str(src.resolve()),
            "keep_word_times": keep_word_times,
            "lexicon": str(Path(lexicon_path).resolve()) if lexicon_path else None,
            "lexicon_sha256": hashlib.sha256(lex).hexdigest() if lexicon_path else None,
            "aligner": "pocketsphinx en-us acoustic model + CMU dictionary"
                       + ("" if keep_word_times else f"; the sentence's ends by Silero VAD, its onset opened by "
                                                     f"{vad.ONSET_LEAD_S * 1000:g} ms"),
            "landmarks": f"dlib 68-point iBUG predictor (face-recognition-models), upscaled x{landmarks.UPSCALE}, "
                         f"{len(landmarks.JITTER)} jittered boxes averaged, [1 2 1]/4 in time keeping closures, inner lips "
                         f"closed where nothing between them differs from lip by Lab dE > {landmarks.NOT_LIP_DELTA_E:g}; "
                         f"gaps up to {landmarks.MAX_GAP_S} s interpolated",
            "max_word_s": align.MAX_WORD_S, "tools": tool_versions()}


def _prepare_out(out: Path, params: dict) -> None:
    """Create OUT, or check that it holds an import of the same parameters; never touch anything else."""
    from synthesis.corpus.demo_talker.build import recorded_parameters

    if out.exists() and not out.is_dir():
        raise ImportError_(f"{out}: exists and is not a folder; choose another OUT")
    if out.exists() and any(out.iterdir()):
        old = recorded_parameters(out) if (out / "corpus.json").is_file() else _read_json(out / MARKER)
        if not isinstance(old, dict) or old.get("talker") != params["talker"]:
            raise ImportError_(f"{out}: is not empty and holds no import of recordings; choose another OUT")
        mine = {k: v for k, v in params.items() if k != "tools"}
        theirs = {k: v for k, v in old.items() if k != "tools"}
        if mine != theirs:
            diff = ", ".join(sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k)))
            raise ImportError_(f"{out}: holds an import with other parameters ({diff}); choose another OUT")
    out.mkdir(parents=True, exist_ok=True)
    if not (out / MARKER).is_file():
        with atomic_path(out / MARKER) as tmp:
            Path(tmp).write_text(json.dumps(params, indent=1))


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None


def parse_shard(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        k, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise ImportError_(f"--shard={text!r} must be K/N, for example 3/10") from None
    if not 1 <= k <= n:
        raise ImportError_(f"--shard={text!r}: K must be between 1 and N")
    return k, n


def import_corpus(src, out, *, workers: int | None = None, shard: tuple[int, int] | None = None,
                  keep_word_times: bool = False, lexicon: str | None = None, progress: bool = True) -> dict:
    """Import (or resume importing) the recordings under ``src`` into the corpus ``out``.

    Returns the summary {"imported", "refused": [(file, reason)], "already", "corpus"}: corpus is the
    corpus.json content, or None for a ``shard`` run (which writes utterances only).
    """
    from tqdm import tqdm

    from synthesis.corpus.importer.align import read_lexicon

    src, out = Path(src), Path(out)
    if not src.is_dir():
        raise ImportError_(f"{src}: no such folder")
    params = import_parameters(src, keep_word_times, lexicon)
    lex = read_lexicon(lexicon) if lexicon else {}
    _prepare_out(out, params)
    recordings, refused = find_recordings(src, exclude=out)
    if not recordings and not refused:
        raise ImportError_(f"{src}: no video files ({', '.join(_video_exts())}) found")
    if shard is not None:
        mine = set(_shard_of(sorted({r.stem for r in recordings} | {f.stem for f, _ in refused}), *shard))
        recordings = [r for r in recordings if r.stem in mine]
        refused = [(f, why) for f, why in refused if f.stem in mine]
    todo = [r for r in recordings if not is_complete(out / r.stem)]
    for r in todo:  # an incomplete folder (folders are renamed when complete, so this is not ours to keep)
        if (out / r.stem).exists():
            shutil.rmtree(out / r.stem)
    for stale in out.glob(".part-*"):
        if shard is None:
            shutil.rmtree(stale, ignore_errors=True)
    already = len(recordings) - len(todo)
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    bar = tqdm(total=len(recordings), initial=already, unit="utt", desc=f"importing {out.name}",
               disable=not progress, smoothing=0.1, file=sys.stderr)
    jobs = [(r, str(out)) for r in todo]
    t0 = time.time()
    imported = 0
    try:
        with worker_results(_import_job, jobs, workers=workers, initializer=_init_worker,
                            initargs=(lex, keep_word_times)) as results:
            for stem, result, problem in results:
                if problem:
                    refused.append((None, problem))
                    tqdm.write(problem, file=sys.stderr)
                else:
                    imported += 1
                bar.update(1)
    finally:
        bar.close()
    problems = [why if f is None else f"{f}: {why}" for f, why in refused]
    summary = {"imported": imported, "already": already, "refused": problems, "wall_s": time.time() - t0,
               "corpus": None}
    if shard is None:
        summary["corpus"] = _finish(out, params, problems)
    return summary


def _video_exts():
    from synthesis.corpus.importer.recordings import VIDEO_EXTS

    return VIDEO_EXTS


def _shard_of(stems: list[str], k: int, n: int) -> list[str]:
    """The K-th (from 1) of N contiguous parts of the sorted stems."""
    size = -(-len(stems) // n)
    return stems[(k - 1) * size: k * size]


def _finish(out: Path, params: dict, problems: list[str]) -> dict:
    """corpus.json (with the split) and import_report.json, from the utterance folders now in OUT."""
    from synthesis.corpus.demo_talker.build import split_of
    from synthesis.corpus.importer.landmarks import landmark_names

    done = sorted(d.name for d in out.iterdir() if d.is_dir() and not d.name.startswith(".") and is_complete(d))
    if len(done) < 3:
        raise ImportError_(f"{out}: only {len(done)} recordings imported; a corpus needs at least 3 (train, val, "
                           "test)" + (": " + "; ".join(problems[:5]) if problems else ""))
    info = {u: _read_json(out / u / ".import.json") or {} for u in done}
    rates = {(i.get("fps"), i.get("audio_rate")) for i in info.values()}
    if len(rates) > 1:
        raise ImportError_(f"{out}: the recordings differ in frame rate or audio rate ({sorted(map(str, rates))}); "
                           "a corpus has one of each: import each rate into its own OUT")
    fps, audio_rate = rates.pop()
    meta = {"name": out.name, "fps": fps, "audio_rate": audio_rate, "landmark_names": landmark_names(),
            "split": split_of(done, 0), "build": params}
    report = {"imported": len(done), "refused": problems,
              "notes": {u: i["notes"] for u, i in info.items() if i.get("notes")}}
    with atomic_path(out / REPORT) as tmp:
        Path(tmp).write_text(json.dumps(report, indent=1))
    with atomic_path(out / "corpus.json") as tmp:
        Path(tmp).write_text(json.dumps(meta, indent=1))
    (out / MARKER).unlink(missing_ok=True)
    return meta


def cmd_import(args) -> int:
    stop_on_sigterm()
    s = import_corpus(args.src, args.out, workers=args.workers, shard=parse_shard(args.shard),
                      keep_word_times=args.keep_word_times, lexicon=args.lexicon)
    for p in s["refused"]:
        print(p)
    done = f"imported {s['imported']} recordings ({s['already']} already there) in {s['wall_s']:.0f} s"
    print(f"{done}; refused {len(s['refused'])}", file=sys.stderr)
    if s["corpus"] is not None:
        n = {k: len(s["corpus"]["split"][k]) for k in SPLITS}
        print(f"corpus {args.out}: {sum(n.values())} utterances (train {n['train']}, val {n['val']}, "
              f"test {n['test']}); refused recordings are listed in {Path(args.out) / REPORT}")
    return 0
