"""Forced alignment of a transcript to its audio with PocketSphinx, onto the corpus's phone set.

PocketSphinx (CMU, BSD licence) ships its US English acoustic model (a continuous HMM set trained on
read and broadcast speech) and the CMU pronouncing dictionary in its wheel: no download, and it aligns
a 3 s GRID sentence in well under a second. Its phones are ARPAbet without stress marks; we lowercase
them, and its silences and fillers become ``sil`` at the ends and ``sp`` inside. ``words.lab`` gets the
transcript's words with the same ``sil``/``sp``. The first word's start and the last word's end are
where a voice activity detector hears the speech start and stop (:mod:`synthesis.corpus.importer.vad`),
not where PocketSphinx's silence model gives up.
"""
from __future__ import annotations

import os
from math import gcd
from pathlib import Path

import numpy as np

from synthesis.corpus import Phone

RATE = 16_000  # Hz: the acoustic model's rate
FRAME_S = 0.01  # PocketSphinx's frame step
MAX_WORD_S = 2.5  # a word aligned longer than this means the transcript does not fit the audio
WORD_MARGIN_S = 0.05  # --keep-word-times: audio around a word that its phones may be aligned into


class AlignError(ValueError):
    """A transcript that cannot be aligned; the message is ``FILE: reason``."""


def read_lexicon(path: str | os.PathLike) -> dict[str, str]:
    """Pronunciations in CMU format (``word  PH1 PH2 ...``, ``;;;`` comments, stress digits allowed)."""
    from synthesis.corpus.importer.transcripts import normalise_word

    lexicon = {}
    path = Path(path)
    try:
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as exc:
        raise AlignError(f"{path}: unreadable lexicon ({exc})") from exc
    for n, line in enumerate(lines, 1):
        if not line.strip() or line.startswith(";;;"):
            continue
        parts = line.split()
        if len(parts) < 2:
            raise AlignError(f"{path}:{n}: expected 'word PHONE PHONE ...', got {line!r}")
        phones = [p.rstrip("012").upper() for p in parts[1:]]
        lexicon.setdefault(normalise_word(parts[0]), " ".join(phones))
    return lexicon


def to_pcm16k(audio: np.ndarray, rate: int) -> bytes:
    from scipy.signal import resample_poly

    g = gcd(RATE, int(rate))
    x = resample_poly(audio.astype(np.float64), RATE // g, int(rate) // g) if rate != RATE else audio
    return (np.clip(x, -1, 1) * 32767).astype(np.int16).tobytes()


class Aligner:
    """PocketSphinx with the dictionary and any lexicon additions.

    Each alignment runs in a fresh decoder (0.1 s to make): a decoder carries its running cepstral mean
    over from one utterance to the next, which would make an utterance's alignment depend on the ones
    the same worker aligned before it, and so on the number of workers.
    """

    def __init__(self, lexicon: dict[str, str] | None = None):
        self.lexicon = dict(lexicon or {})
        self.decoder = self._decoder()

    def _decoder(self):
        from pocketsphinx import Decoder

        d = Decoder(lm=None, samprate=RATE, loglevel="FATAL")
        for word, phones in self.lexicon.items():
            try:
                d.add_word(word, phones, True)
            except RuntimeError as exc:
                raise AlignError(f"the pronunciation {phones!r} of {word!r} in the lexicon: {exc} "
                                 "(phones must be the model's ARPAbet)") from exc
        return d

    def check_words(self, words: list[str], where: Path) -> None:
        unknown = [w for w in dict.fromkeys(words) if self.decoder.lookup_word(w) is None]
        if unknown:
            raise AlignError(f"{where}: unknown word{'s' * (len(unknown) > 1)} {', '.join(map(repr, unknown))}: not "
                             "in the CMU dictionary; give the pronunciation with --lexicon FILE (CMU format)")

    def _align(self, pcm: bytes, words: list[str]):
        """PocketSphinx's two passes: (word path [(word, start s, end s)] or None, phone alignment
        [(word or silence, [(phone, start s, end s)])] or None where the second pass fails)."""
        d = self.decoder = self._decoder()
        try:
            d.set_align_text(" ".join(words))
            d.start_utt()
            d.process_raw(pcm, full_utt=True)
            d.end_utt()
            path = [(s.word, s.start_frame * FRAME_S, (s.end_frame + 1) * FRAME_S) for s in d.seg() or []
                    if s.end_frame >= s.start_frame and s.word not in ("<s>", "</s>")]
        except RuntimeError:  # no path through the words reaches the end of the audio
            return None, None
        try:  # the second pass gives the phone and state durations
            d.set_alignment()
            d.start_utt()
            d.process_raw(pcm, full_utt=True)
            d.end_utt()
            al = d.get_alignment() or []
            phones = [(w.name, [(p.name, p.start * FRAME_S, (p.start + p.duration) * FRAME_S) for p in w]) for w in al]
        except RuntimeError:
            phones = None
        if phones is not None and (not phones or any(not ph for _, ph in phones)):
            phones = None
        return path, phones

    def align(self, audio: np.ndarray, rate: int, words: list[str], *, where: Path,
              times: list[tuple[float, float]] | None = None) -> tuple[list[Phone], list[Phone]]:
        """(phones, words) covering the audio from 0 to its end; ``times`` keeps the given word boundaries.

        Where PocketSphinx's phone pass fails after its word pass succeeded (one GRID sentence in ten),
        the phones are aligned inside each word's span of the word pass, as with ``times``. Without
        ``times``, the speech's two ends are the voice activity detector's (:func:`bound_ends`).
        """
        from synthesis.corpus.importer.vad import heard_span

        self.check_words(words, where)
        duration = len(audio) / rate
        span = None
        if times is None:
            pcm = to_pcm16k(audio, rate)
            span = heard_span(pcm)
            path, segs = self._align(pcm, words)
            got = [w for w, _, _ in path or [] if not _is_silence(w)]
            if len(got) != len(words):
                raise AlignError(f"{where}: the transcript does not fit the audio (the aligner found no path "
                                 f"through its {len(words)} words in {duration:.2f} s of sound)")
            if segs is None:
                times = [(s, e) for w, s, e in path if not _is_silence(w)]
        if times is not None:
            segs = self._align_in_times(audio, rate, words, times, duration, where)
        for w, ph in segs:
            if not _is_silence(w) and ph[-1][2] - ph[0][1] > MAX_WORD_S:
                raise AlignError(f"{where}: the transcript does not fit the audio ({w!r} would last "
                                 f"{ph[-1][2] - ph[0][1]:.2f} s)")
        phones, word_labs = _labels(segs, duration)
        return bound_ends(phones, word_labs, *span, duration) if span else (phones, word_labs)

    def _align_in_times(self, audio, rate, words, times, duration, where):
        if times[-1][1] > duration + FRAME_S or times[0][0] < 0:
            raise AlignError(f"{where}: the transcript does not fit the audio (its words run from {times[0][0]:.2f} "
                             f"to {times[-1][1]:.2f} s, the audio lasts {duration:.2f} s)")
        segs, t = [], 0.0
        for w, (start, end) in zip(words, times):
            if start > t:
                segs.append(("<sil>", [("SIL", t, start)]))
            lo, hi = max(0.0, start - WORD_MARGIN_S), min(duration, end + WORD_MARGIN_S)
            piece = audio[int(lo * rate): int(hi * rate)]
            _, aligned = self._align(to_pcm16k(piece, rate), [w])
            ph = [p for _, pp in aligned or [] for p in pp if not _is_silence(p[0])]
            if ph:
                b = np.clip([lo + s for _, s, _ in ph] + [lo + ph[-1][2]], start, end)
                b[0], b[-1] = start, end
                b = np.maximum.accumulate(b)
                names = [p for p, _, _ in ph]
            else:  # too short for the model's 3-state phones: share the word's span evenly
                names = self.decoder.lookup_word(w).split()
                b = np.linspace(start, end, len(names) + 1)
            segs.append((w, [(p, b[i], b[i + 1]) for i, p in enumerate(names) if b[i + 1] > b[i]]))
            t = end
        if t < duration:
            segs.append(("<sil>", [("SIL", t, duration)]))
        return segs


def bound_ends(phones: list[Phone], words: list[Phone], start: float, end: float,
               duration: float) -> tuple[list[Phone], list[Phone]]:
    """``phones`` and ``words`` (each covering 0 to ``duration``, ``sil`` at the ends) with the first
    spoken label of each starting at ``start`` and the last ending at ``end``, ``sil`` before and after.
    An end stays where it was where moving it would leave the first or last phone no time (a detector
    that heard the speech somewhere else)."""
    spoken = [p for p in phones if p.label != "sil"]
    move_start = bool(spoken) and start < spoken[0].end - FRAME_S
    move_end = bool(spoken) and end > spoken[-1].start + FRAME_S
    out = []
    for labs in (phones, words):
        core = [p for i, p in enumerate(labs) if not (p.label == "sil" and i in (0, len(labs) - 1))]
        if move_start:
            core[0] = Phone(start, core[0].end, core[0].label)
        if move_end:
            core[-1] = Phone(core[-1].start, min(end, duration), core[-1].label)
        lead = [Phone(0.0, core[0].start, "sil")] if core[0].start > 0 else []
        trail = [Phone(core[-1].end, duration, "sil")] if core[-1].end < duration else []
        out.append(lead + core + trail)
    return out[0], out[1]


def _is_silence(label: str) -> bool:
    return label in ("<sil>", "<s>", "</s>", "SIL") or label.startswith(("+", "["))


def _labels(segs, duration: float) -> tuple[list[Phone], list[Phone]]:
    """phones.lab and words.lab from aligned segments: silences merged, ``sil`` at the ends, ``sp`` inside."""
    phones, words = [], []
    for w, ph in segs:
        if _is_silence(w) or all(_is_silence(p) for p, _, _ in ph):
            start, end = ph[0][1], ph[-1][2]
            if phones and phones[-1].label == "sp":
                phones[-1] = words[-1] = Phone(phones[-1].start, end, "sp")
            elif end > start:
                phones.append(Phone(start, end, "sp"))
                words.append(Phone(start, end, "sp"))
            continue
        for p, s, e in ph:
            phones.append(Phone(float(s), float(e), "sp" if _is_silence(p) else p.lower()))
        words.append(Phone(float(ph[0][1]), float(ph[-1][2]), w.lower().split("(")[0]))
    # the labels cover the audio: 0 to its end
    phones[0] = Phone(0.0, phones[0].end, phones[0].label)
    words[0] = Phone(0.0, words[0].end, words[0].label)
    phones[-1] = Phone(phones[-1].start, duration, phones[-1].label)
    words[-1] = Phone(words[-1].start, duration, words[-1].label)
    for labs in (phones, words):
        for i in (0, -1):
            if labs[i].label == "sp":
                labs[i] = Phone(labs[i].start, labs[i].end, "sil")
    return phones, words
