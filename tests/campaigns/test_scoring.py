"""Scoring functions against hand-computed cases and exact statistics."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from articulation.campaigns import scoring as sc
from articulation.campaigns.outcome import CLASSES
from articulation.errors import ParameterError


def test_wilson_hand_values():
    # z = 1.959964; 5/10: centre (0.5 + 0.19208)/1.38415 = 0.5, half 0.26340
    lo, hi = sc.wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.236593, 0.763407), abs=1e-6)
    # 0/10: upper bound z^2/(n + z^2) = 3.84146/13.84146
    assert sc.wilson_interval(0, 10) == pytest.approx((0.0, 0.277533), abs=1e-6)
    assert sc.wilson_interval(10, 10) == pytest.approx((0.722467, 1.0), abs=1e-6)
    # 90 %: z = 1.644854, 1/4
    z = 1.6448536269514722
    p = 0.25
    c = (p + z * z / 8) / (1 + z * z / 4)
    h = z * math.sqrt(p * (1 - p) / 4 + z * z / 64) / (1 + z * z / 4)
    assert sc.wilson_interval(1, 4, 0.9) == pytest.approx((c - h, c + h), abs=1e-12)


def test_wilson_exact_coverage():
    """The exact coverage of the 95 % Wilson interval (summing the binomial pmf over the k whose
    interval holds p) is close to nominal: within [0.92, 0.98] for these n, p."""
    for n, p in ((20, 0.1), (30, 0.3), (50, 0.5), (100, 0.8)):
        ks = np.arange(n + 1)
        inside = [lo <= p <= hi for lo, hi in (sc.wilson_interval(int(k), n) for k in ks)]
        cover = float(np.sum(stats.binom.pmf(ks, n, p)[inside]))
        assert 0.92 <= cover <= 0.98, (n, p, cover)


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 400).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))),
    st.floats(0.5, 0.999),
)
def test_wilson_properties(kn, conf):
    k, n = kn
    lo, hi = sc.wilson_interval(k, n, conf)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    if k < n:  # more successes never lower the interval
        lo2, hi2 = sc.wilson_interval(k + 1, n, conf)
        assert lo2 >= lo - 1e-12 and hi2 >= hi - 1e-12


def test_wilson_rejects_bad_input():
    for k, n in ((3, 2), (-1, 5), (0, 0)):
        with pytest.raises(ParameterError):
            sc.wilson_interval(k, n)


def test_poisson_interval_hand_values():
    # Garwood: k = 0 -> [0, -ln(0.025)] = [0, 3.68888]; k = 1 -> [0.025318, 5.571643]
    assert sc.poisson_interval(0, 1.0) == pytest.approx((0.0, 3.688879), abs=1e-5)
    assert sc.poisson_interval(1, 1.0) == pytest.approx((0.0253178, 5.571643), abs=1e-5)
    # a rate: 4 alarms in 2000 h = 2 per 1000 h, exposure in thousands of hours
    lo, hi = sc.poisson_interval(4, 2.0)
    assert lo < 2.0 < hi and (lo, hi) == pytest.approx((0.5449, 5.1209), abs=1e-3)


def test_confusion_matrix_hand_case():
    truth = ["bearing", "bearing", "none", "sensor", "valve"]
    pred = ["bearing", "sensor", "none", "sensor", "none"]
    m = sc.confusion_matrix(truth, pred)
    idx = {c: i for i, c in enumerate(CLASSES)}
    assert m.sum() == 5
    assert m[idx["bearing"], idx["bearing"]] == 1
    assert m[idx["bearing"], idx["sensor"]] == 1
    assert m[idx["none"], idx["none"]] == 1
    assert m[idx["valve"], idx["none"]] == 1
    assert np.trace(m) == 3
    with pytest.raises(ParameterError):
        sc.confusion_matrix(["bearing"], ["gearbox"])


def test_roc_hand_case():
    pos, neg = [0.5, 1.5, 2.5, -math.inf], [0.2, 1.2]
    r = sc.roc_points(pos, neg, [1.0, 2.0])
    assert r["tpr"] == [0.5, 0.25] and r["fpr"] == [0.5, 0.0]
    # corners (0,0), (0,.25), (.5,.5), (1,1): 0.5*.25*... trapezoids = 0.0625 + 0.375 - ...
    assert r["auc"] == pytest.approx(0.5 * 0.5 * (0.25 + 0.5) + 0.5 * (0.5 + 1.0) / 2)


def test_roc_perfect_and_useless():
    th = np.linspace(0.1, 10, 50)
    perfect = sc.roc_points([5.0] * 10, [0.05] * 10, th)
    assert perfect["auc"] == pytest.approx(1.0)
    same = sc.roc_points([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], np.linspace(0.5, 3.5, 31))
    assert same["auc"] == pytest.approx(0.5)


def test_quantile_mass_and_alpha_lambda():
    q = {0.05: 80.0, 0.5: 100.0, 0.95: 120.0}
    assert sc.quantile_mass(q, 80.0, 120.0) == pytest.approx(0.9)
    # F(88) = 0.05 + 0.45 * 8/20 = 0.23 -> mass in [88, 132] = 0.95 - 0.23
    assert sc.quantile_mass(q, 88.0, 132.0) == pytest.approx(0.72)
    # tails beyond the outer quantiles never count
    assert sc.quantile_mass(q, 0.0, 1e9) == pytest.approx(0.9)
    ok, mass = sc.alpha_lambda(100.0, q, alpha=0.2, beta=0.5)
    assert ok and mass == pytest.approx(0.9)
    ok, mass = sc.alpha_lambda(200.0, q, alpha=0.2, beta=0.5)  # cone [160, 240]
    assert not ok and mass == 0.0
    ok, mass = sc.alpha_lambda(130.0, q, alpha=0.1, beta=0.5)  # cone [117, 143]
    assert not ok and mass == pytest.approx(0.95 - (0.5 + 0.45 * 17 / 20))
    with pytest.raises(ParameterError):
        sc.quantile_mass({0.05: 3.0, 0.5: 2.0}, 0, 1)


def test_quantile_mass_matches_a_uniform_distribution():
    """For a uniform RUL on [a, b] the quantile CDF is exact: mass = overlap / (b - a)."""
    a, b = 50.0, 150.0
    q = {p: a + p * (b - a) for p in (0.0, 0.25, 0.5, 0.75, 1.0)}
    for lo, hi in ((60, 70), (40, 160), (149, 200)):
        want = (min(hi, b) - max(lo, a)) / (b - a)
        assert sc.quantile_mass(q, lo, hi) == pytest.approx(want)


def test_first_detection_respects_onset_and_levels():
    alarms = [
        {"t_s": 5.0, "level": None, "class": "sensor"},
        {"t_s": 12.0, "level": "warning", "class": "bearing"},
        {"t_s": 20.0, "level": "action", "class": "bearing"},
    ]
    assert sc.first_detection(alarms, 10.0, {"warning", "action", "stop"})["t_s"] == 12.0
    assert sc.first_detection(alarms, 10.0, {"action"})["t_s"] == 20.0
    assert sc.first_detection(alarms, 0.0, {"stop"})["t_s"] == 5.0
    assert sc.first_detection(alarms, 30.0, {"warning"}) is None
