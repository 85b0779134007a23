"""Checks of the ISO 8608 road model and the road-to-member transfer (simulator.road)."""

import math

import numpy as np
import pytest
import scipy.signal

from articulation.errors import DimensionError, ParameterError
from articulation.simulator import road

GD_N0_TABLE_1E6_M3 = {
    "A": 16,
    "B": 64,
    "C": 256,
    "D": 1024,
    "E": 4096,
    "F": 16384,
    "G": 65536,
    "H": 262144,
}  # ISO 8608 geometric means, 10⁻⁶ m³


def test_class_table_is_iso_8608_and_the_psd_falls_as_the_inverse_square_of_wavenumber():
    for cls, value in GD_N0_TABLE_1E6_M3.items():
        assert road.ROAD_CLASS_GD_N0_M3[cls] == pytest.approx(value * 1e-6, rel=1e-12)
    n = np.array([0.011, 0.1, 1.0, 2.83])
    psd = road.road_displacement_psd(n, "C")
    assert psd == pytest.approx(256e-6 * (n / 0.1) ** -2.0, rel=1e-12)
    with pytest.raises(ParameterError, match="road_class"):
        road.road_displacement_psd(n, "Z")


def test_profile_psd_follows_iso_8608_over_the_band():
    dx = 0.05
    x = np.arange(2**20) * dx  # 52 km
    h = road.road_profile(x, "C", np.random.default_rng(42))
    n, psd = scipy.signal.welch(h, fs=1.0 / dx, nperseg=2**14, detrend=False)
    # Welch averages K ≈ 2·2^20/2^14 = 128 segments: ±1/√K ≈ 9 % per bin; each octave band
    # below averages ≥ 9 bins, so its 4σ band is ±12 %. The 0.02–2 cycles/m range keeps clear of
    # the band edges, where the Hann window's leakage smears the cut-off.
    edges = 0.02 * 2.0 ** np.arange(0, 7.5)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (n >= lo) & (n < hi)
        ratio = np.mean(psd[sel] / road.road_displacement_psd(n[sel], "C"))
        assert ratio == pytest.approx(1.0, abs=0.12), (lo, hi)
    sel = (n >= 0.02) & (n <= 2.0)
    slope = np.polyfit(np.log(n[sel]), np.log(psd[sel]), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.05)  # waviness w = 2


def test_profile_variance_is_the_psd_integral_within_its_sampling_spread():
    dx = 0.05
    x = np.arange(2**19) * dx
    n_k = np.fft.rfftfreq(x.size, dx)
    band = (n_k >= road.ISO8608_BAND_CPM[0]) & (n_k <= road.ISO8608_BAND_CPM[1])
    g = road.road_displacement_psd(n_k[band], "B") / (x.size * dx)  # Gd·Δn per bin
    expected = g.sum()
    # each bin's power is exponential (χ²₂/2), so the relative spread of the sum is √Σg²/Σg
    spread = math.sqrt(np.sum(g**2)) / expected
    variances = [np.var(road.road_profile(x, "B", np.random.default_rng(s))) for s in range(4)]
    for v in variances:
        assert v == pytest.approx(expected, rel=4 * spread)
    # and the analytic integral Gd(n0)·n0²·(1/n_lo − 1/n_hi) agrees with the bin sum to 2 %
    lo, hi = road.ISO8608_BAND_CPM
    assert expected == pytest.approx(64e-6 * 0.01 * (1 / lo - 1 / hi), rel=2e-2)


def test_same_seed_same_profile_and_classes_scale_by_two():
    x = np.linspace(0.0, 500.0, 10001)
    a = road.road_profile(x, "C", np.random.default_rng(3))
    b = road.road_profile(x, "C", np.random.default_rng(3))
    c = road.road_profile(x, "C", np.random.default_rng(4))
    d = road.road_profile(x, "D", np.random.default_rng(3))
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.allclose(d, 2.0 * a, rtol=1e-12, atol=0)  # Gd ×4 per class: amplitude ×2
    assert abs(np.mean(a)) < 1e-12  # no DC bin


def test_profile_rejects_bad_grids():
    with pytest.raises(ParameterError, match="uniformly"):
        road.road_profile(np.array([0, 1, 2, 4, 5, 6, 7, 8.0]), "A", np.random.default_rng())
    with pytest.raises(DimensionError):
        road.road_profile(np.zeros((4, 4)), "A", np.random.default_rng())
    with pytest.raises(ParameterError, match="Generator"):
        road.road_profile(np.arange(10.0), "A", 42)


def _two_dof_body_acceleration(f_hz, qc: road.QuarterCarParameters):
    """Independent re-derivation: solve the quarter-car's 2×2 complex equations per frequency."""
    out = []
    for f in np.atleast_1d(f_hz):
        s = 2j * math.pi * f
        ks, cs, kt = (
            qc.suspension_stiffness_n_per_m,
            qc.suspension_damping_n_s_per_m,
            qc.tyre_stiffness_n_per_m,
        )
        a = np.array(
            [
                [qc.sprung_mass_kg * s**2 + cs * s + ks, -(cs * s + ks)],
                [-(cs * s + ks), qc.unsprung_mass_kg * s**2 + cs * s + ks + kt],
            ]
        )
        zs, _ = np.linalg.solve(a, np.array([0.0, kt]))  # unit road elevation
        out.append(s**2 * zs)
    return np.array(out)


def test_quarter_car_response_is_the_two_dof_model_and_its_sampled_filter_reproduces_it():
    qc = road.QuarterCarParameters()
    f = np.array([0.5, 1.2, 5.0, 10.7, 25.0, 60.0])
    assert np.allclose(
        road.quarter_car_body_acceleration_response(f, qc),
        _two_dof_body_acceleration(f, qc),
        rtol=1e-10,
    )
    # wheel hop and body mode where the sensors note puts them (4.1: ≈ 11 Hz and 1–1.5 Hz)
    grid = np.linspace(3.0, 30.0, 2701)
    gain = np.abs(road.quarter_car_body_acceleration_response(grid, qc))
    assert 10.0 < grid[np.argmax(gain)] < 11.5
    # the sampled filter reproduces |H| in steady state: the bilinear transform maps f to the
    # analog frequency (fs/π)·tan(πf/fs), i.e. +0.3 % at 30 Hz and 1 kHz
    fs = 1000.0
    t = np.arange(20000) / fs
    for freq in (2.0, 10.7, 30.0):
        z = 1e-3 * np.sin(2 * math.pi * freq * t)
        acc = road.quarter_car_body_acceleration(z, fs, qc)[10000:]
        amp = math.sqrt(2.0) * np.std(acc)
        warped = fs / math.pi * math.tan(math.pi * freq / fs)
        assert amp == pytest.approx(1e-3 * abs(_two_dof_body_acceleration(warped, qc)[0]), rel=1e-3)
        assert amp == pytest.approx(1e-3 * abs(_two_dof_body_acceleration(freq, qc)[0]), rel=5e-3)
    # a constant elevation gives no output at all (filter starts in its static state)
    # (round-off of the static initial state: ~1e-11 m/s² for 0.07 m)
    assert np.max(np.abs(road.quarter_car_body_acceleration(np.full(500, 0.07), fs, qc))) < 1e-9


def _predicted_rms(speed_mps, road_class, qc, band=road.ISO8608_BAND_CPM):
    """√∫|H(f)|²·Gz(f) df with Gz(f) = Gd(f/v)/v over the band mapped to time."""
    f = np.geomspace(band[0] * speed_mps, band[1] * speed_mps, 20000)
    gz = road.road_displacement_psd(f / speed_mps, road_class) / speed_mps
    h2 = np.abs(road.quarter_car_body_acceleration_response(f, qc)) ** 2
    return math.sqrt(np.trapezoid(h2 * gz, f))


def test_road_excitation_scales_with_square_root_of_speed():
    # Documented law: with w = 2 the road velocity input is white with level ∝ v, so a response
    # whose pass band lies inside the ISO band mapped to time has RMS ∝ √v. Checked on one axle
    # (the two-axle average adds a speed-dependent wheelbase comb, see docs/joint-mechanics.md).
    qc = road.QuarterCarParameters()
    params = road.RoadTransferParameters(axle_positions_m=(0.0,), axle_weights=(1.0,))
    fs = 500.0
    t = np.arange(int(240 * fs)) / fs
    predicted = {v: _predicted_rms(v, "C", qc) for v in (30 / 3.6, 60 / 3.6)}
    assert predicted[60 / 3.6] / predicted[30 / 3.6] == pytest.approx(math.sqrt(2), rel=0.02)
    for v, rms_expected in predicted.items():
        vib = road.joint_road_vibration(t, v, "C", np.random.default_rng(8), params)
        # heave averages two independent tracks: variance halves
        rms = math.sqrt(2.0) * np.std(vib.heave_mps2)
        # 240 s of a ≈ 10 Hz-wide process: variance estimate spread ≈ 1/√(B·T) ≈ 2 %, and the
        # long-wave body mode adds more; 10 % on the RMS is > 4σ
        assert rms == pytest.approx(rms_expected, rel=0.10)
    # stopping: zero speed, zero road vibration
    still = road.joint_road_vibration(t[:1000], 0.0, "C", np.random.default_rng(8), params)
    assert np.max(np.abs(still.heave_mps2)) < 1e-9 and np.max(np.abs(still.roll_mps2)) < 1e-9


def test_member_base_accelerations_are_realistic_and_structured():
    fs = 1000.0
    t = np.arange(int(60 * fs)) / fs
    rms = {}
    for cls in ("B", "C"):
        for kmh in (30.0, 60.0):
            base = road.road_base_accelerations(t, kmh / 3.6, cls, np.random.default_rng(1))
            for member, a in base.items():
                assert a.shape == (t.size, len(road.MEMBER_ROAD_COUPLING[member][0]))
                rms[cls, kmh, member] = np.sqrt(np.mean(a**2, axis=0))
    values = np.concatenate(list(rms.values()))
    # brief: tenths of m/s² (with the members' own response on top, see joint_mechanics)
    assert values.min() > 0.05 and values.max() < 1.0
    # class C is twice class B exactly (same seed, amplitudes ×2)
    for key, value in rms.items():
        if key[0] == "C":
            assert value == pytest.approx(2 * rms["B", key[1], key[2]], rel=1e-9)
    # left and right members differ (independent tracks); their lateral axes share the roll
    base = road.road_base_accelerations(t, 50 / 3.6, "C", np.random.default_rng(2))
    left, right = base["metalastik_left"], base["metalastik_right"]
    corr = np.corrcoef(left[:, 0], right[:, 0])[0, 1]
    assert abs(corr) < 0.9
    assert np.array_equal(left[:, 1], right[:, 1])
    with pytest.raises(ParameterError, match="member"):
        road.road_base_accelerations(t[:100], 10.0, "C", np.random.default_rng(), ["wheel"])
    with pytest.raises(ParameterError, match="speed"):
        road.joint_road_vibration(t[:100], -1.0, "C", np.random.default_rng())


def test_time_varying_speed_follows_the_distance():
    # A drive that stops half-way: after the stop the axles stand still, the vibration decays.
    fs = 500.0
    t = np.arange(int(20 * fs)) / fs
    speed = np.where(t < 10.0, 12.0, 0.0)
    vib = road.joint_road_vibration(t, speed, "C", np.random.default_rng(6))
    moving = np.std(vib.heave_mps2[(t > 2) & (t < 10)])
    stopped = np.std(vib.heave_mps2[t > 16])  # ≥ 6 s after stopping: body mode decays
    assert moving > 0.1 and stopped < 1e-2 * moving


def _composed_vibration(t, speed, road_class, rng, params):
    """joint_road_vibration re-derived from the documented steps and the public pieces:
    trapezoidal distance, an FFT-friendly grid, two road_profile tracks (left first),
    numpy.interp at every axle, quarter_car_body_acceleration, the axle weights."""
    import scipy.fft
    import scipy.integrate

    distance = scipy.integrate.cumulative_trapezoid(speed, t, initial=0.0)
    offsets = np.asarray(params.axle_positions_m)
    step = params.profile_spacing_m
    lo = distance[0] + offsets.min() - 2 * step
    hi = distance[-1] + offsets.max() + 2 * step
    n_grid = scipy.fft.next_fast_len(max(8, int(np.ceil((hi - lo) / step)) + 1), real=True)
    grid = lo + step * np.arange(n_grid)
    body = []
    for h in [road.road_profile(grid, road_class, rng, band_cpm=params.band_cpm) for _ in range(2)]:
        z = np.interp(distance[:, None] + offsets[None, :], grid, h)
        acc = road.quarter_car_body_acceleration(z, 1.0 / (t[1] - t[0]), params.quarter_car)
        body.append(sum(acc[:, a] * w for a, w in enumerate(params.axle_weights)))
    return 0.5 * (body[0] + body[1]), 0.5 * (body[0] - body[1])


@pytest.mark.parametrize("axles", [None, ((1.591, -4.914, -6.0), (0.5, 0.3, 0.2))])
def test_compiled_road_pass_equals_interp_and_the_quarter_car(axles):
    # the one compiled pass (grid lookup without a search, the quarter-car's sections, heave
    # and roll) against numpy.interp + scipy's sosfilt: bit for bit with two axles of weight
    # ½ (any order of the weighted sum is exact then), to rounding with three uneven axles
    fs = 1000.0
    t = np.arange(20_000) / fs
    speed = 8.0 + 6.0 * np.sin(2 * np.pi * t / 7.0) ** 2  # speeding up and slowing down
    params = (
        road.RoadTransferParameters()
        if axles is None
        else road.RoadTransferParameters(axle_positions_m=axles[0], axle_weights=axles[1])
    )
    vib = road.joint_road_vibration(t, speed, "C", np.random.default_rng(5), params)
    heave, roll = _composed_vibration(t, speed, "C", np.random.default_rng(5), params)
    if axles is None:
        np.testing.assert_array_equal(vib.heave_mps2, heave)
        np.testing.assert_array_equal(vib.roll_mps2, roll)
    else:
        scale = np.max(np.abs(heave))
        np.testing.assert_allclose(vib.heave_mps2, heave, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(vib.roll_mps2, roll, rtol=0, atol=1e-12 * scale)
    assert np.std(vib.heave_mps2) > 0.01  # a real road signal was compared
    # the members' base accelerations: heave·g_h + roll·g_r, each axis a contiguous column
    base = road.road_base_accelerations(t, speed, "C", np.random.default_rng(5), params=params)
    for member, a in base.items():
        g_heave, g_roll = road.MEMBER_ROAD_COUPLING[member]
        for j in range(a.shape[1]):
            np.testing.assert_array_equal(
                a[:, j], vib.heave_mps2 * g_heave[j] + vib.roll_mps2 * g_roll[j]
            )
            assert a[:, j].flags.c_contiguous
    with pytest.raises(ParameterError, match="uniformly spaced"):
        road.joint_road_vibration(np.r_[t[:10], t[11:20]], 5.0, "C", np.random.default_rng())
    with pytest.raises(ParameterError, match="band_cpm"):
        road.joint_road_vibration(
            t[:100],
            5.0,
            "C",
            np.random.default_rng(),
            road.RoadTransferParameters(band_cpm=(1.0, 0.5)),
        )
