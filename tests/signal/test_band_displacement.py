"""Band displacement (eq 29 bin by bin): analytic tones, random motion, streaming."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.signal.band_displacement import (
    BandDisplacement,
    band_amplitude_from_acceleration,
)

FS = 1000.0


def test_tone_inside_the_band_reads_its_displacement_amplitude():
    t = np.arange(4000) / FS
    for f, x0 in ((12.0, 50e-6), (15.0, 0.1e-3), (20.3, 7e-6)):
        acc = -x0 * (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * t + 0.3)
        amp = band_amplitude_from_acceleration(acc.reshape(4, 1000, 1), FS, [15.0])
        # the Hann window leaks a tone into the neighbouring bins, which are divided by their
        # own omega^2: at most +-1.2 % for 1 Hz bins at 12 Hz
        np.testing.assert_allclose(amp[:, 0], x0, rtol=0.015)


def test_tones_outside_the_band_are_rejected():
    t = np.arange(2000) / FS
    acc = 5.0 * np.sin(2 * np.pi * 2.0 * t) + 2.0 * np.sin(2 * np.pi * 60.0 * t)
    amp = band_amplitude_from_acceleration(acc.reshape(2, 1000, 1), FS, [15.0])
    assert np.all(amp < 1e-6)  # m, against 30 mm (2 Hz) and 14 um (60 Hz) if let through


def test_random_motion_matches_the_displacement_computed_directly():
    """Band-limited random displacement: the estimate from acceleration equals the same band
    power computed from the displacement itself (Parseval, bin by bin), to the window's
    leakage between neighbouring bins (about 1 %)."""
    rng = np.random.default_rng(4)
    n = 1000 * 20
    f = np.fft.rfftfreq(n, 1 / FS)
    spec = (rng.normal(size=f.size) + 1j * rng.normal(size=f.size)) * ((f > 9) & (f < 22))
    x = np.fft.irfft(spec, n) * 1e-3
    acc = np.fft.irfft(-((2 * np.pi * f) ** 2) * np.fft.rfft(x), n)
    amp = band_amplitude_from_acceleration(acc.reshape(20, 1000, 1), FS, [15.0])[:, 0]
    hann = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(1000) / 1000)
    xs = np.fft.rfft(x.reshape(20, 1000) * hann, axis=1)
    fb = np.fft.rfftfreq(1000, 1 / FS)
    band = (fb >= 15 / np.sqrt(2)) & (fb <= 15 * np.sqrt(2))
    direct = np.sqrt(np.sum(np.abs(xs[:, band]) ** 2, axis=1) * 4 / (1000 * np.sum(hann**2)))
    np.testing.assert_allclose(amp, direct, rtol=0.03)
    assert abs(np.mean(amp / direct) - 1) < 0.01


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(1, 5999), max_size=8, unique=True))
def test_streaming_any_cuts_gives_the_same_windows(cuts):
    rng = np.random.default_rng(1)
    acc = rng.normal(size=(6000, 2))
    whole = BandDisplacement([12.0, 18.0], FS).process(0, acc)
    est = BandDisplacement([12.0, 18.0], FS)
    ts, amps = [], []
    edges = [0, *sorted(cuts), 6000]
    for i, (a, b) in enumerate(zip(edges, edges[1:], strict=False)):
        if i == 2:  # checkpoint and restore midway
            est = BandDisplacement.from_state_dict(est.state_dict(), [12.0, 18.0], FS)
        part = est.process(a, acc[a:b])
        assert len(part) == part.amplitude_m.shape[0]
        ts.append(part.t_s)
        amps.append(part.amplitude_m)
    np.testing.assert_array_equal(np.concatenate(ts), whole.t_s)
    np.testing.assert_array_equal(np.concatenate(amps), whole.amplitude_m)


def test_windows_sit_on_the_clock_grid_and_restart_after_a_gap():
    est = BandDisplacement([15.0], FS)
    # starts mid-window: first boundary is 1.0 s
    np.testing.assert_allclose(est.process(250, np.zeros((2000, 1))).t_s, [2.0])
    # gap: restart at 5.0 s
    np.testing.assert_allclose(est.process(5000, np.zeros((1500, 1))).t_s, [6.0])
    with pytest.raises(ValueError, match="whole number"):
        BandDisplacement([15.0], FS, window_s=0.0105)


def test_a_restarted_estimator_forgets_the_partial_window():
    acc = np.random.default_rng(2).normal(size=(3000, 1))
    est = BandDisplacement([15.0], FS, window_s=0.5)
    assert len(est.process(0, acc[:700])) == 1  # [0, 0.5) done, 200 samples of [0.5, 1) held
    fresh = est.restarted()
    assert (fresh.f_nominal_hz.tolist(), fresh.fs_hz, fresh.window_s) == ([15.0], FS, 0.5)
    # the held samples would complete [0.5, 1) with 300 more; the restarted one waits for
    # the next boundary
    np.testing.assert_allclose(est.process(700, acc[700:1000]).t_s, [1.0])
    assert len(fresh.process(700, acc[700:1000])) == 0
    again = fresh.process(1000, acc[1000:1500])
    np.testing.assert_array_equal(again.amplitude_m, est.process(1000, acc[1000:1500]).amplitude_m)
