"""The MFCC front end: its frame count and timing, its settings, and agreement with an independent reference."""
from __future__ import annotations

import numpy as np
import pytest

from synthesis.features.mfcc import FrontEnd, FrontEndError, mfcc, n_mfcc_frames


def speech_like(duration_s: float = 3.0, rate: int = 16000, seed: int = 0) -> np.ndarray:
    """A voiced source with moving formants, an amplitude envelope and noise bursts, (n,) float32."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * rate)) / rate
    f0 = 120 + 20 * np.sin(2 * np.pi * 0.7 * t)
    phase = 2 * np.pi * np.cumsum(f0) / rate
    f1 = 500 + 300 * np.sin(2 * np.pi * 1.3 * t)
    f2 = 1500 + 500 * np.sin(2 * np.pi * 0.9 * t)
    x = np.zeros_like(t)
    for h in range(1, 40):
        fh = h * f0
        amp = np.exp(-(((fh - f1) / 200) ** 2)) + 0.5 * np.exp(-(((fh - f2) / 300) ** 2)) + 0.1
        x += amp * np.sin(h * phase) / h
    x = x * (0.5 + 0.5 * np.sin(2 * np.pi * 2.1 * t))
    x += 0.05 * rng.standard_normal(len(t)) * (np.sin(2 * np.pi * 0.5 * t) > 0.5)
    return (0.3 * x / np.abs(x).max()).astype(np.float32)


def test_it_agrees_with_python_speech_features_on_every_coefficient():
    import python_speech_features as psf

    fe = FrontEnd()
    x = speech_like()
    ours = mfcc(x, 16000)
    # psf frames start at sample 0; half a window of zeros in front centres its frame i at i * hop too.
    ref = psf.mfcc(np.concatenate([np.zeros(fe.frame_len // 2), x]), samplerate=16000, winlen=0.02, winstep=0.01,
                   numcep=40, nfilt=40, nfft=fe.n_fft, lowfreq=64, highfreq=8000, preemph=0.97, ceplifter=0,
                   appendEnergy=False, winfunc=np.hamming)
    n = min(len(ours), len(ref)) - 2  # psf drops/pads the last frames differently
    corr = np.array([np.corrcoef(ours[:n, k], ref[:n, k])[0, 1] for k in range(40)])
    assert corr.min() >= 0.99, f"coefficient {corr.argmin()} correlates {corr.min():.4f}"


def test_frame_count_follows_the_duration_whatever_the_rate():
    for rate in (8000, 16000, 22050, 44100, 48000):
        for d in (0.5, 1.234, 2.0):
            n = int(round(d * rate))
            assert mfcc(np.zeros(n, np.float32), rate).shape == (n_mfcc_frames(n / rate), 40)
    assert n_mfcc_frames(1.0) == 100 and n_mfcc_frames(1.004) == 100 and n_mfcc_frames(1.006) == 101


def test_frame_i_is_centred_at_i_hops():
    # A click at 0.5 s must put its energy peak in frame 50.
    x = np.zeros(16000, np.float32)
    x[8000] = 1.0
    c0 = mfcc(x, 16000)[:, 0]
    assert int(np.argmax(c0)) == 50
    assert c0[50] > c0[49] + 10 and c0[50] > c0[51] + 10  # frames 49, 51 see the click at a window edge


def test_other_rates_and_stereo_give_the_same_features():
    import librosa

    x16 = speech_like()
    x44 = librosa.resample(x16, orig_sr=16000, target_sr=44100, res_type="soxr_hq")
    a, b = mfcc(x16, 16000), mfcc(np.stack([x44, x44], axis=1), 44100)
    assert a.shape == b.shape
    corr = [np.corrcoef(a[:, k], b[:, k])[0, 1] for k in range(25)]
    assert min(corr) > 0.98


def test_output_is_float32_and_finite_even_for_silence():
    m = mfcc(np.zeros(1600, np.float32), 16000)
    assert m.dtype == np.float32 and np.isfinite(m).all()
    # silence is floored: c0 equals sqrt(n_mels) * log(floor) under the orthonormal DCT
    assert m[3, 0] == pytest.approx(np.sqrt(40) * np.log(FrontEnd().log_floor), rel=1e-5)


def test_settings_round_trip_and_bad_values_are_refused():
    fe = FrontEnd(n_mels=30, n_ceps=30)
    assert FrontEnd.from_dict(fe.to_dict()) == fe
    with pytest.raises(FrontEndError, match="hop_ms=0 must be positive"):
        FrontEnd(hop_ms=0)
    with pytest.raises(FrontEndError, match="n_ceps=50 must be at most n_mels"):
        FrontEnd(n_ceps=50)
    with pytest.raises(FrontEndError, match="fmax=12000"):
        FrontEnd(fmax=12000)
    with pytest.raises(FrontEndError, match="unknown front-end settings"):
        FrontEnd.from_dict({"rate": 16000, "bogus": 1})
    with pytest.raises(FrontEndError, match="mono or stereo, got 6 channels"):
        mfcc(np.zeros((1000, 6), np.float32), 16000)


def test_threads_do_not_change_the_features():
    # Longer than one resampling piece (65,536 samples), so the signal is cut and the FFT batches split.
    from scipy.signal import resample_poly

    from synthesis.features.mfcc import resample

    x = speech_like(4.0, 44100, seed=3)
    assert np.array_equal(resample(x, 44100, 16000, workers=3), resample_poly(x, 160, 441))
    assert np.array_equal(mfcc(x, 44100, workers=1), mfcc(x, 44100, workers=3))
    with pytest.raises(FrontEndError, match="workers=0 must be at least 1"):
        mfcc(x, 44100, workers=0)


def test_a_forked_child_computes_features_with_threads_of_its_own():
    import multiprocessing as mp

    x = speech_like(4.0, 44100, seed=3)
    want = mfcc(x, 44100, workers=2)  # the parent's thread pool exists now
    with mp.get_context("fork").Pool(1) as pool:
        got = pool.apply_async(mfcc, (x, 44100), {"workers": 2}).get(timeout=60)  # hangs without the fix
    assert np.array_equal(got, want)


@pytest.mark.parametrize("rate", [44100, 48000, 22050, 16000])
def test_the_streaming_resampler_equals_the_whole_sounds_and_holds_back_a_millisecond(rate):
    from synthesis.features.mfcc import StreamingResampler, resample

    x = np.random.default_rng(rate).normal(0, 0.1, int(1.3 * rate)).astype(np.float32)
    whole = resample(x, rate, 16000)
    for chunk in (rate // 50, 777, 4096):
        stream, out = StreamingResampler(rate, 16000), []
        for i in range(0, len(x), chunk):
            out.append(stream.push(x[i:i + chunk]))
            heard = min(i + chunk, len(x)) / rate * 16000
            assert stream.done >= heard - 16  # within 1 ms of the sound heard
        out.append(stream.push(np.empty(0, np.float32), last=True))
        assert np.allclose(np.concatenate(out), whole, atol=1e-6)
