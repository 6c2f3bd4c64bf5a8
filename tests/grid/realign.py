"""Realign an imported corpus with today's aligner, into a new corpus that shares everything else.

    python tests/grid/realign.py CORPUS OUT [--workers 2]

OUT gets each utterance's ``phones.lab`` and ``words.lab`` from ``Aligner.align`` over the utterance's own
``audio.wav`` and ``text.txt`` (the same audio and words the import aligned), and links to the rest of
what the import wrote (the video, the landmarks), not to the features (the reference depends on the
labels), so ``synthesis corpus import-report OUT --reference ...`` and the GRID pipeline
(``tests/grid/pipeline.sh OUT ...``) run on it without decoding the videos or tracking the faces again.
Resumable: an utterance whose labels are there is skipped. An utterance that no longer aligns is
reported by name and left out.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from synthesis.corpus import Corpus, write_lab  # noqa: E402

IMPORTED = ("audio.wav", "video.mp4", "landmarks.npy", "text.txt")  # what an import writes, but the labels
_ALIGNER = None


def _realign(job: tuple[str, str, str]) -> tuple[str, str | None]:
    global _ALIGNER
    from synthesis.corpus.importer.align import Aligner
    from synthesis.corpus.importer.transcripts import read_transcript
    from synthesis.media import read_audio

    utt, src, dst = job
    src, dst = Path(src), Path(dst)
    _ALIGNER = _ALIGNER or Aligner()
    try:
        audio, rate = read_audio(src / "audio.wav")
        phones, words = _ALIGNER.align(audio, rate, read_transcript(src / "text.txt").words,  # audio.wav is mono
                                       where=src / "text.txt")
    except ValueError as exc:
        return utt, str(exc)
    tmp = dst.with_name(dst.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name in IMPORTED:
        os.symlink((src / name).resolve(), tmp / name)
    write_lab(tmp / "phones.lab", phones)
    write_lab(tmp / "words.lab", words)
    tmp.rename(dst)
    return utt, None


def main(argv=None) -> int:
    from tqdm import tqdm

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("corpus", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    corpus = Corpus(args.corpus)
    args.out.mkdir(parents=True, exist_ok=True)
    for f in ("corpus.json", "import_report.json"):
        if (corpus.root / f).is_file() and not (args.out / f).exists():
            shutil.copy(corpus.root / f, args.out / f)
    todo = [(u, str(corpus.root / u), str(args.out / u)) for u in corpus.ids() if not (args.out / u).is_dir()]
    problems = []
    with ProcessPoolExecutor(args.workers) as pool:
        for utt, problem in tqdm(pool.map(_realign, todo, chunksize=4), total=len(todo), desc="realign",
                                 unit="utt"):
            if problem:
                problems.append(problem)
                print(problem, file=sys.stderr)
    print(f"{args.out}: {len(todo) - len(problems)} utterances realigned, {len(problems)} no longer align")
    if problems:
        (args.out / "realign_problems.json").write_text(json.dumps(problems, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
