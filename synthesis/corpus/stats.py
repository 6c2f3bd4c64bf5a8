"""``python -m synthesis corpus stats DIR``: how much is in a corpus, and whether the face follows the speech.

Prints the size (utterances, hours of audio, bytes on disk), the pauses (share of sentences with an
``sp``, their durations) and the lip table: per phone class, the mean inner-lip opening and the mean
mouth width (px) over the video frames whose time k / fps falls inside a phone of the class.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from synthesis.corpus import Corpus, CorpusError

#: The classes of the issue's "the face follows the speech" check.
PHONE_CLASSES = {
    "bilabial /p b m/": ("p", "b", "m"),
    "open vowel /aa ae ah ao/": ("aa", "ae", "ah", "ao"),
    "rounded /uw ow w/": ("uw", "ow", "w"),
    "spread /iy/": ("iy",),
    "rest sil": ("sil",),
    "pause sp": ("sp",),
}


def _point(names: list[str], name: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise CorpusError(f"landmark {name!r} is not among the corpus's landmark_names: the lip table needs the "
                         "demo talker's landmarks") from None


def lip_table(corpus: Corpus, ids: list[str] | None = None, progress: bool = False) -> dict[str, dict[str, float]]:
    """{class: {"frames", "opening_px", "width_px", "opening_median_px"}} over the utterances ``ids``."""
    names = list(corpus.meta["landmark_names"])
    up, lo = _point(names, "inner_lip_upper_1"), _point(names, "inner_lip_lower_1")
    left, right = _point(names, "outer_lip_left_corner"), _point(names, "outer_lip_right_corner")
    acc = {c: ([], []) for c in PHONE_CLASSES}
    label_class = {lab: c for c, labs in PHONE_CLASSES.items() for lab in labs}
    ids = corpus.ids() if ids is None else ids
    if progress:
        from tqdm import tqdm

        ids = tqdm(ids, unit="utt", desc="lip table", file=sys.stderr)
    for utt in ids:
        lm = corpus.landmarks(utt)
        opening = lm[:, lo, 1] - lm[:, up, 1]
        width = lm[:, right, 0] - lm[:, left, 0]
        t = np.arange(len(lm)) / corpus.fps
        for p in corpus.phones(utt):
            c = label_class.get(p.label)
            if c is None:
                continue
            m = (t >= p.start) & (t < p.end)
            acc[c][0].append(opening[m])
            acc[c][1].append(width[m])
    table = {}
    for c, (o, w) in acc.items():
        o, w = np.concatenate(o) if o else np.zeros(0), np.concatenate(w) if w else np.zeros(0)
        table[c] = {"frames": int(len(o)), "opening_px": float(o.mean()) if len(o) else float("nan"),
                    "opening_median_px": float(np.median(o)) if len(o) else float("nan"),
                    "width_px": float(w.mean()) if len(w) else float("nan")}
    return table


def _disk_bytes(root: Path) -> int:
    return sum(f.stat().st_size for f in root.rglob("*") if f.is_file())


def open_corpus(root) -> tuple[Corpus, bool]:
    """The corpus at ``root``, or the finished utterances of a demo-talker build still in progress.

    Returns (corpus, in_progress). A build in progress has no corpus.json yet (it is written last):
    its finished utterance folders are read as one "train" split.
    """
    root = Path(root)
    if (root / "corpus.json").is_file() or not (root / ".build.json").is_file():
        return Corpus(root), False
    from synthesis.corpus.demo_talker import build as demo_talker, face

    c = Corpus.__new__(Corpus)
    c.root = root
    done = sorted(d.name for d in root.iterdir() if d.is_dir() and not d.name.startswith(".")
                  and demo_talker.is_complete(d))
    c.meta = {"fps": demo_talker.FPS, "audio_rate": demo_talker.AUDIO_RATE,
              "landmark_names": list(face.LANDMARK_NAMES), "split": {"train": done, "val": [], "test": []}}
    return c, True


def cmd_stats(args) -> int:
    c, in_progress = open_corpus(args.corpus)
    ids = c.ids()
    if in_progress:
        print(f"{c.root}: a build in progress: the {len(ids)} utterances finished so far")
    audio_s, with_sp, pauses = 0.0, 0, []
    for utt in ids:
        phones = c.phones(utt)
        audio_s += phones[-1].end
        sp = [p.duration for p in phones if p.label == "sp"]
        with_sp += bool(sp)
        pauses += sp
    print(f"corpus {c.root}: {len(ids)} utterances (train {len(c.ids('train'))}, val {len(c.ids('val'))}, "
          f"test {len(c.ids('test'))})")
    print(f"audio: {audio_s / 3600:.2f} h ({audio_s:.0f} s, {audio_s / max(len(ids), 1):.2f} s per sentence)")
    print(f"on disk: {_disk_bytes(c.root) / 1e6:.0f} MB")
    if pauses:
        print(f"pauses: {with_sp} of {len(ids)} sentences ({100 * with_sp / max(len(ids), 1):.1f} %) have an sp; "
              f"{len(pauses)} sp of {min(pauses) * 1000:.0f}-{max(pauses) * 1000:.0f} ms (median "
              f"{np.median(pauses) * 1000:.0f} ms), {sum(p > 0.34 for p in pauses)} longer than 340 ms")
    else:
        print(f"pauses: none of {len(ids)} sentences has an sp")
    table = lip_table(c, ids, progress=sys.stderr.isatty())
    print()
    print(f"{'phone class':26s} {'frames':>7s} {'inner-lip opening px':>21s} {'(median)':>9s} {'mouth width px':>15s}")
    for name, row in table.items():
        print(f"{name:26s} {row['frames']:7d} {row['opening_px']:21.2f} {row['opening_median_px']:9.2f} "
              f"{row['width_px']:15.2f}")
    bil, opn = table["bilabial /p b m/"]["opening_px"], table["open vowel /aa ae ah ao/"]["opening_px"]
    rnd, iy = table["rounded /uw ow w/"]["width_px"], table["spread /iy/"]["width_px"]
    print()
    print(f"bilabial opening / open-vowel opening = {bil / opn:.3f} (below 0.25: {'yes' if bil < opn / 4 else 'NO'})")
    print(f"rounded width / iy width = {rnd / iy:.3f} (narrower: {'yes' if rnd < iy else 'NO'})")
    print(f"opening at rest in sil: median {table['rest sil']['opening_median_px']:.2f} px, "
          f"mean {table['rest sil']['opening_px']:.2f} px (the mean includes the 80 ms blends into speech)")
    if args.figures:
        for p in write_figures(c, args.utt or ids[0], args.figures):
            print(f"wrote {p}")
    return 0


# ------------------------------------------------------------------------------------------- figures
FIGURE_CLASSES = {"open-vowel": ("open vowel", ("aa", "ae", "ao")), "bilabial": ("bilabial closure", ("p", "b", "m")),
                  "rounded-vowel": ("rounded vowel", ("uw", "ow"))}


def write_figures(corpus: Corpus, utt: str, out) -> list[Path]:
    """Three frames of ``utt`` (an open vowel, a bilabial closure, a rounded vowel) and its spectrogram.

    Each frame is the one nearest the middle of the longest phone of its class in the utterance.
    Writes ``demo-<class>.png`` and ``demo-spectrogram.png`` into ``out``; returns the paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from synthesis.media import read_video_frames

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    phones, frames = corpus.phones(utt), read_video_frames(corpus.path(utt, "video.mp4"))
    text = corpus.text(utt)
    paths = []
    for key, (title, labels) in FIGURE_CLASSES.items():
        cands = [p for p in phones if p.label in labels]
        if not cands:
            raise CorpusError(f"{corpus.path(utt, 'phones.lab')}: no {title} ({' '.join(labels)}) to show")
        p = max(cands, key=lambda p: p.duration)
        k = min(int(round((p.start + p.end) / 2 * corpus.fps)), len(frames) - 1)
        fig, ax = plt.subplots(figsize=(3.6, 3.9), dpi=100)
        ax.imshow(frames[k])
        ax.set_axis_off()
        ax.set_title(f"{title}: /{p.label}/, frame {k} ({k / corpus.fps:.2f} s)\n{utt}: {text}", fontsize=7)
        fig.tight_layout()
        paths.append(out / f"demo-{key}.png")
        fig.savefig(paths[-1])
        plt.close(fig)

    audio, rate = corpus.audio(utt)
    audio = audio if audio.ndim == 1 else audio.mean(1)
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True, gridspec_kw=dict(height_ratios=[3, 1]))
    a0.specgram(audio, NFFT=1024, Fs=rate, noverlap=896, cmap="magma", vmin=-130)
    a0.set_ylim(0, 6000)
    a0.set_ylabel("frequency, Hz")
    a0.set_title(f"{utt}: {text}", fontsize=9)
    for p in phones:
        a0.axvline(p.start, color="w", lw=0.4, alpha=0.6)
        a0.text((p.start + p.end) / 2, 5650, p.label, color="w", ha="center", fontsize=7)
    art = corpus.path(utt, "articulators.npz")
    if art.is_file():
        a = np.load(art)
        t = np.arange(len(a["F0"])) / corpus.fps
        a1.plot(t, a["F0"], label="F0, Hz")
        a1.set_ylabel("F0, Hz")
        ax2 = a1.twinx()
        ax2.plot(t, a["LD"], color="C1", label="lip distance LD, cm")
        ax2.set_ylabel("LD, cm", color="C1")
    a1.set_xlabel("time, s")
    fig.tight_layout()
    paths.append(out / "demo-spectrogram.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)
    return paths
