"""Section-13 evaluation: the oscillation classes, and Table 2 cases pinned to their values.

The pinned values are those of ``tests/golden/golden.json`` (tools/golden.py, written before
the structural step of the code), so that a refactoring which moves a Table 2 figure fails here
and not only in the golden check.
"""

import math

import numpy as np
import pytest

from articulation.campaigns.paper import CaseKey, run_case
from articulation.simulator.evaluation import classify_oscillation


def test_no_oscillation_is_classified_none_not_decaying():
    for peaks in (np.zeros(0), np.array([0.01])):
        assert classify_oscillation(peaks, hit_stop=False) == ("none", None)


def test_oscillation_classes_follow_the_geometric_mean_amplitude_ratio():
    decay = 0.02 * 0.5 ** np.arange(5)
    grow = 0.02 * 1.1 ** np.arange(5)
    flat = np.full(5, 0.02)
    assert classify_oscillation(decay, False) == ("decays", pytest.approx(0.5))
    assert classify_oscillation(grow, False) == ("grows", pytest.approx(1.1))
    assert classify_oscillation(flat, False) == ("sustained", pytest.approx(1.0))
    # only the first 6 ratios count: a late growth does not turn a decay around
    late = np.concatenate([0.02 * 0.5 ** np.arange(7), [1.0, 2.0, 4.0]])
    assert classify_oscillation(late, False)[0] == "decays"
    assert classify_oscillation(decay, hit_stop=True) == ("grows", math.inf)


# (load, manoeuvre, km/h, strategy): accomplished, stable, oscillation, MASA deg, peak gamma
# deg, max chamber pressure bar, closed-loop accomplished, closed-loop max deviation m.
PINNED = {
    ("empty", "lane-change", 80.0, "D0"): (
        False,
        False,
        "grows",
        1.3675829546022042,
        57.867244064736205,
        7.695566995277294,
        False,
        2.340876217475435,
    ),
    ("loaded", "turn-15m", 25.0, "alg"): (
        True,
        True,
        "none",
        1.680490733311763,
        25.780565833826646,
        28.451492351072222,
        True,
        0.24374871623040417,
    ),
    ("empty", "lane-change", 60.0, "Dmax"): (
        True,
        True,
        "none",
        0.4139820867398611,
        0.17141993384770005,
        33.90039608892385,
        True,
        0.07000605674057268,
    ),
    ("empty", "turn-15m", 10.0, "alg"): (
        True,
        True,
        "none",
        0.3114203880866784,
        25.664983736371898,
        3.5801126248482755,
        True,
        0.25049767652364474,
    ),
}


@pytest.mark.parametrize("key", list(PINNED), ids=lambda k: "/".join(map(str, k)))
def test_table2_case_keeps_its_pinned_figures(key):
    acc, stable, osc, masa, peak, p_max, cl_acc, cl_dev = PINNED[key]
    row = run_case(CaseKey(*key))
    assert (row["accomplished"], row["stable"], row["oscillation"]) == (acc, stable, osc)
    got = (
        row["mean_abs_slip_angle_deg"],
        row["peak_articulation_angle_deg"],
        row["max_damper_pressure_bar"],
        row["closed_loop"]["max_path_deviation_m"],
    )
    # bit-identical on one machine; 1e-9 leaves room for another libm, not for a change
    assert got == pytest.approx((masa, peak, p_max, cl_dev), rel=1e-9)
    assert row["closed_loop"]["accomplished"] is cl_acc
