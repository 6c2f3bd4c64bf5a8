"""The MFCC front end gives the features it gave before it was made faster (issue 15).

``tests/data/mfcc_pinned.npz`` holds c0-c39 of a seeded speech-like signal at 16, 44.1 and 48 kHz as
the front end computed them before any speed-up (commit d039e70, float64 ``np.fft`` of 2048 points per
frame). Every later implementation must stay within 1e-3 absolute of them on every coefficient of
every frame. ``python tests/test_mfcc_pinned.py`` rewrote the file once; it refuses to overwrite it.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_mfcc import speech_like  # noqa: E402

from synthesis.features.mfcc import mfcc  # noqa: E402

PINNED = Path(__file__).parent / "data" / "mfcc_pinned.npz"
RATES = (16000, 44100, 48000)
SECONDS = 2.0
TOLERANCE = 1e-3  # absolute, on every cepstrum of every frame


def pinned_input(rate: int) -> np.ndarray:
    """The signal the fixture was computed from: speech_like at ``rate`` with a seed per rate."""
    return speech_like(SECONDS, rate, seed=rate)


@pytest.mark.parametrize("rate", RATES)
def test_it_gives_the_pinned_features_at_every_rate(rate):
    want = np.load(PINNED)[str(rate)]
    got = mfcc(pinned_input(rate), rate)
    assert got.shape == want.shape == (200, 40)
    err = np.abs(got - want)
    frame, coef = np.unravel_index(err.argmax(), err.shape)
    assert err.max() <= TOLERANCE, f"{rate} Hz: c{coef} of frame {frame} is off by {err.max():.2e}"


def test_the_pinned_signal_is_the_one_the_fixture_was_made_from():
    # If numpy's generator ever changed, the features would differ for that reason, not the front end's.
    digest = np.load(PINNED)["input_sums"]
    assert np.allclose([np.abs(pinned_input(r)).astype(np.float64).sum() for r in RATES], digest, rtol=1e-6)


if __name__ == "__main__":
    if PINNED.exists():
        sys.exit(f"{PINNED} exists; the pinned features are today's only once: delete it by hand to remake")
    PINNED.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(PINNED, **{str(r): mfcc(pinned_input(r), r) for r in RATES},
                        input_sums=np.array([np.abs(pinned_input(r)).astype(np.float64).sum() for r in RATES]))
    print(f"{PINNED}: c0-c39 of {SECONDS} s at {RATES} Hz")
