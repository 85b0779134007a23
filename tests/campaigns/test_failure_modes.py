"""Campaign scores from every failure mode of a member: collector margins against each mode's
own threshold, snapshots of every mode, the ROC over the faulted member kind's modes and the RUL
per mode (synthetic records with hand-computed answers)."""

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from articulation.campaigns import outcome as oc
from articulation.campaigns import scoring as sc
from articulation.campaigns.spec import ScoringOptions
from articulation.errors import DataError
from articulation.signal.health import HealthState
from articulation.signal.reports import IndicatorLimits, IndicatorSeries, RemainingLife
from articulation.simulator.faults import Fault

MODES = {
    "bearing": {
        "bearing.wear": {"indicator": "bearing.displacement_m", "unit": "m"},
        "bearing.play": {"indicator": "bearing.impact_kurtosis", "unit": "1"},
    },
    "mount_left": {
        "mount_left.wear": {"indicator": "mount_left.displacement_m", "unit": "m"},
        "mount_left.lost_motion": {"indicator": "mount_left.impact_kurtosis", "unit": "1"},
    },
}


def _median_runs(x, w):
    """Running medians by an explicit loop (independent of the sliding-window code)."""
    return [float(np.median(x[i : i + w])) for i in range(len(x) - w + 1)]


# ------------------------------------------------------------------------------------------
# Margins per failure mode
# ------------------------------------------------------------------------------------------


def test_failure_mode_margins_hand_case():
    t = np.array([0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0])
    v = np.array([1.0, 5.0, 1.0, 2.0, 8.0, 8.0, 2.0, 8.0])
    d = oc.failure_mode_margins(t, v, 30.0, 4.0, n_windows=11, windows=(1, 3, 5))
    assert (d["n_windows"], d["n_valid_pre"], d["n_valid_post"]) == (11, 3, 5)
    assert d["warning_threshold"] == 4.0
    assert d["pre"] == {"1": 5.0 / 4, "3": 1.0 / 4, "5": None}  # median(1, 5, 1) = 1
    # post: 2 8 8 2 8 -> 3-medians 8 8 8 -> 2.0; the 5-median is 8 -> 2.0
    assert d["post"] == {"1": 2.0, "3": 2.0, "5": 2.0}
    none = oc.failure_mode_margins(t, v, 30.0, None)
    assert all(x is None for x in (*none["pre"].values(), *none["post"].values()))
    assert none["warning_threshold"] is None
    with pytest.raises(ValueError, match="1-D of one length"):
        oc.failure_mode_margins(t, v[:-1], 30.0, 1.0)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.01, 100.0), min_size=1, max_size=30),
    st.floats(0.1, 50.0),
    st.integers(0, 30),
    st.sampled_from([1, 3, 5, 9]),
)
def test_failure_mode_margins_match_a_direct_derivation(values, warn, n_pre, w):
    v = np.asarray(values)
    t = np.arange(v.size, dtype=float)
    onset = float(min(n_pre, v.size))
    d = oc.failure_mode_margins(t, v, onset, warn, windows=(w,))
    for phase, part in (("pre", v[t < onset]), ("post", v[t >= onset])):
        runs = _median_runs(part, w)
        want = max(runs) / warn if runs else None
        assert d[phase][str(w)] == (pytest.approx(want, rel=1e-12) if want is not None else None)


# ------------------------------------------------------------------------------------------
# The collector
# ------------------------------------------------------------------------------------------


def _update(name, t, values, valid):
    return IndicatorSeries(
        name, "1", np.asarray(t, float), np.asarray(values, float), np.asarray(valid, bool)
    )


def _trip_streams(trip_s):
    band_t = np.arange(0.0, trip_s, oc.TRUTH_WINDOW_S)
    zeros = np.zeros(band_t.size)
    band = {f"xband.{m}.{a}_m": zeros for m in MODES for a in ("x", "y")}
    return SimpleNamespace(truth=SimpleNamespace(band_t_s=band_t, band=band))


def test_collector_margins_per_failure_mode_against_its_own_threshold():
    """Two trips of synthetic monitor updates: every failure mode's valid smoothed windows are
    kept in case time and scored against that mode's own warning threshold; invalid windows
    and indicators that belong to no failure mode (the per-window kurtosis) are left out."""
    case = SimpleNamespace(drive=SimpleNamespace(trip_s=60.0), duration_s=120.0)
    fault = Fault("mount_wear", "mount_left", 70.0, 1e-3)
    col = oc._CaseCollector(case, fault, ("mount_left",), MODES)
    lm = {
        0: ([10, 20, 30, 40, 50], [3.0, 3.2, 99.0, 3.1, 3.3], [1, 1, 0, 1, 1]),
        1: ([5, 15, 25, 35, 45, 55], [12.0, 13.0, 14.0, 15.0, 16.0, 17.0], [1] * 6),
    }
    disp = {
        0: ([2, 4, 6], [1e-6, 2e-6, 1.5e-6], [1, 1, 1]),
        1: ([2, 4, 6, 8], [1.2e-6, 2.2e-6, 1.4e-6, 1.6e-6], [1, 1, 1, 0]),
    }
    for j, offset in ((0, 1000.0), (1, 5000.0)):
        t, v, ok = lm[j]
        td, vd, okd = disp[j]
        u = SimpleNamespace(
            series={},
            indicators=[
                _update("mount_left.impact_kurtosis", np.add(t, offset), v, ok),
                _update(
                    "mount_left.window_impact_kurtosis",
                    np.add(t, offset),
                    [500.0] * len(t),
                    [1] * len(t),
                ),
                _update("mount_left.displacement_m", np.add(td, offset), vd, okd),
            ],
        )
        col(j, j * 60.0, offset, _trip_streams(60.0), [u])
    last = {
        "mount_left": {
            "failure_modes": {
                "mount_left.wear": {"limits": {"warning": 2e-6}},
                "mount_left.lost_motion": {"limits": {"warning": 6.0}},
            }
        }
    }
    mg = col.margins(last)
    lost = mg["mount_left"]["mount_left.lost_motion"]
    assert lost["indicator"] == "mount_left.impact_kurtosis" and lost["unit"] == "1"
    assert (lost["n_windows"], lost["n_valid_pre"], lost["n_valid_post"]) == (11, 5, 5)
    assert lost["warning_threshold"] == 6.0
    # pre (case t < 70): 3.0 3.2 3.1 3.3 (trip 0; the 99 was invalid), 12 (case t 65);
    # post: 13 14 15 16 17 (case t 75..115)
    assert lost["pre"]["1"] == pytest.approx(12.0 / 6.0)
    assert lost["pre"]["3"] == pytest.approx(3.3 / 6.0)  # medians 3.1 3.2 3.3
    assert lost["post"]["1"] == pytest.approx(17.0 / 6.0)
    assert lost["post"]["3"] == pytest.approx(16.0 / 6.0)
    assert lost["post"]["5"] == pytest.approx(15.0 / 6.0)
    assert lost["post"]["9"] is None  # only 5 windows after onset
    wear = mg["mount_left"]["mount_left.wear"]
    assert (wear["n_windows"], wear["n_valid_pre"], wear["n_valid_post"]) == (7, 6, 0)
    assert wear["pre"]["1"] == pytest.approx(2.2e-6 / 2e-6)
    assert wear["pre"]["5"] == pytest.approx(1.5e-6 / 2e-6)  # medians of 6: 1.5 1.5 -> 1.5
    # an old snapshot (one indicator, no failure modes) gives the band displacement's limits
    old = col.margins({"mount_left": {"limits": {"warning": 2e-6}, "rul_h": None}})
    assert old["mount_left"]["mount_left.wear"]["pre"]["1"] == pytest.approx(1.1)
    assert old["mount_left"]["mount_left.lost_motion"]["warning_threshold"] is None


def test_snapshot_keeps_every_failure_mode_of_a_real_monitor():
    from articulation.signal.monitor import VehicleMonitor

    h = VehicleMonitor("bus").health()
    modes = oc.failure_mode_indicators(h)
    assert list(modes["bearing"]) == ["bearing.wear", "bearing.play"]
    assert list(modes["mount_right"]) == ["mount_right.wear", "mount_right.lost_motion"]
    assert list(modes["metalastik_left"]) == ["metalastik_left.wear"]
    # the play and lost-motion modes watch an indicator other than the band displacement
    assert modes["bearing"]["bearing.play"]["indicator"] != "bearing.displacement_m"
    # give each mode its own limits and RUL: the snapshot must keep them apart
    c = h.components["mount_left"]
    inds = list(c.indicators)
    inds[1] = dataclasses.replace(
        inds[1],
        value=9.0,
        limits=IndicatorLimits(6.0, 12.0, 18.0, 18.0),
        rul=RemainingLife(3600.0, 7200.0, 10800.0),
    )
    lost_mode = c.failure_modes["mount_left.lost_motion"]
    modes_ = {
        **c.failure_modes,
        "mount_left.lost_motion": dataclasses.replace(lost_mode, state=HealthState.WARNING),
    }
    c = dataclasses.replace(c, indicators=tuple(inds), failure_modes=modes_)
    h = dataclasses.replace(h, components={**h.components, "mount_left": c})
    snap = oc.health_snapshot(h, 120.0)
    m = snap["members"]["mount_left"]
    lost = m["failure_modes"]["mount_left.lost_motion"]
    assert (lost["value"], lost["state"], lost["limits"]["warning"], lost["rul_h"]["p50"]) == (
        9.0,
        "warning",
        6.0,
        2.0,
    )
    # the top-level entry is the band displacement's, as in the single-indicator records
    assert m["rul_h"] is None and m["limits"] == m["failure_modes"]["mount_left.wear"]["limits"]
    assert oc.snapshot_failure_modes(m, "mount_left") is m["failure_modes"]
    assert list(oc.snapshot_failure_modes({"rul_h": None}, "bumper_left")) == ["bumper_left.wear"]
    with pytest.raises(DataError):
        oc.snapshot_failure_modes({"state": "ok"}, "bumper_left")
    bearing = dataclasses.replace(h.components["bearing"], indicators=())
    bad = dataclasses.replace(h, components={"bearing": bearing})
    with pytest.raises(DataError, match="one indicator per failure mode"):
        oc.failure_mode_indicators(bad)


# ------------------------------------------------------------------------------------------
# ROC over the faulted member kind's failure modes
# ------------------------------------------------------------------------------------------


def _margin(post, pre=None):
    return {"pre": {"5": pre}, "post": {"5": post}}


def _mount_margins(wear_l, lost_l, wear_r=None, lost_r=None, phase="post"):
    def entry(x):
        return _margin(x) if phase == "post" else _margin(None, x)

    return {
        "bearing": {"bearing.wear": entry(0.5), "bearing.play": entry(0.4)},
        "mount_left": {"mount_left.wear": entry(wear_l), "mount_left.lost_motion": entry(lost_l)},
        "mount_right": {
            "mount_right.wear": entry(wear_r),
            "mount_right.lost_motion": entry(lost_r),
        },
    }


def _case(kind, target, severity):
    f = Fault(kind, target, 10.0, severity)
    return SimpleNamespace(
        fault_kind=kind, target=target, duration_s=100.0, fault_object=lambda f=f: f
    )


@pytest.fixture
def separating_records():
    """Mount faults whose band displacement does not move (the same margins as the nominal
    runs) while the lost-motion mode separates them; one nominal run has a high lost-motion
    margin on the other mount, which must count against the mount ROC."""
    rng = np.random.default_rng(7)
    # on the 0.01 grid of the sweep's thresholds, so that the sweep visits every distinct score
    wear = np.round(rng.uniform(0.5, 1.2, 12), 2)
    pos = [
        (
            _case("mount_wear", "mount_left", 1e-3),
            {"margins": _mount_margins(float(wear[i]), float(rng.uniform(2.0, 3.0)))},
        )
        for i in range(6)
    ]
    neg = [
        (
            None,
            {
                "margins": _mount_margins(
                    float(wear[6 + i]), float(rng.uniform(0.4, 0.9)), 0.6, 0.5, phase="pre"
                )
            },
        )
        for i in range(6)
    ]
    return pos, neg, wear


def test_roc_auc_comes_from_the_impact_mode(separating_records):
    pos, neg, wear = separating_records
    th = np.round(np.arange(0.01, 4.0, 0.01), 2)
    opt = ScoringOptions(roc_thresholds=tuple(th))
    curve = sc._roc_curves(pos, neg, opt)["mount_wear"]
    assert curve["member_kind"] == "mount"
    assert curve["failure_modes"] == ["wear", "lost_motion"]
    assert curve["auc"] == pytest.approx(1.0)
    assert curve["by_failure_mode"]["lost_motion"]["auc"] == pytest.approx(1.0)
    assert curve["positives_scored_by"] == {"wear": 0, "lost_motion": 6}
    # the wear mode alone: its AUC is the Mann-Whitney statistic of the two margin sets (the
    # grid steps between every distinct value, so the trapezoids are exact)
    u = stats.mannwhitneyu(wear[:6], np.maximum(wear[6:], 0.6)).statistic
    assert curve["by_failure_mode"]["wear"]["auc"] == pytest.approx(u / 36, abs=1e-12)
    # a nominal run with lost motion above every positive on the *other* mount costs AUC
    hot = _mount_margins(0.6, 0.5, 0.6, 3.5, phase="pre")
    worse = sc._roc_curves(pos, [*neg[:-1], (None, {"margins": hot})], opt)["mount_wear"]
    assert worse["auc"] == pytest.approx(5 / 6)
    # ... but not the bearing ROC: only the faulted member kind's modes enter its score
    bpos = [
        (
            _case("bearing_play", "bearing", 1e-3),
            {
                "margins": {
                    **_mount_margins(0.1, 0.1),
                    "bearing": {"bearing.wear": _margin(0.9), "bearing.play": _margin(2.5)},
                }
            },
        )
    ]
    bear = sc._roc_curves(bpos, [*neg[:-1], (None, {"margins": hot})], opt)["bearing_play"]
    assert bear["failure_modes"] == ["wear", "play"] and bear["auc"] == pytest.approx(1.0)
    assert bear["positives_scored_by"] == {"wear": 0, "play": 1}


def test_kind_score_and_old_records():
    mg = sc.case_margins({"margins": _mount_margins(1.1, 2.5, 0.7, 3.0)})
    assert sc.kind_score(mg, "post", 5, "mount") == (3.0, "lost_motion")
    assert sc.kind_score(mg, "post", 5, "mount", {"wear"}) == (1.1, "wear")
    assert sc.kind_score(mg, "post", 5, "metalastik") == (-math.inf, None)
    assert sc.kind_score(mg, "pre", 5, "mount") == (-math.inf, None)
    # a tie goes to the band displacement (mode_order), whatever the dict order
    tie = sc.case_margins(
        {
            "margins": {
                "mount_left": {
                    "mount_left.lost_motion": _margin(2.0),
                    "mount_left.wear": _margin(2.0),
                }
            }
        }
    )
    assert sc.kind_score(tie, "post", 5, "mount") == (2.0, "wear")
    # a record of the single-indicator collector reads as its band displacement mode
    old = sc.case_margins({"margins": {"mount_left": _margin(1.4), "bearing": _margin(0.3)}})
    assert old == {
        "mount_left": {"mount_left.wear": _margin(1.4)},
        "bearing": {"bearing.wear": _margin(0.3)},
    }
    assert sc.kind_score(old, "post", 5, "mount") == (1.4, "wear")
    with pytest.raises(DataError, match="mount_left"):
        sc.case_margins({"margins": {"mount_left": {"n_windows": 3}}})


# ------------------------------------------------------------------------------------------
# RUL per failure mode
# ------------------------------------------------------------------------------------------


def _rul(t, eol, bias):
    """RUL quantiles (h) at case time t: median (1 + bias) x the true RUL, +-10 %."""
    r = (eol - t) * (1 + bias) / 3600.0
    return {"p5": 0.9 * r, "p50": r, "p95": 1.1 * r}


def test_rul_scores_each_failure_mode_and_the_first_to_predict():
    """The band displacement predicts first but 60 % long; the lost-motion mode predicts later
    and right. The headline follows the first predictor (fails), the lost-motion mode on its
    own passes at every lambda (mass 0.9 inside the +-20 % cone, analytic)."""
    eol, onset = 4000.0, 100.0
    snaps = []
    for t in np.arange(60.0, 3900.0, 60.0):
        wear = _rul(t, eol, 0.6) if t >= 300 else None
        lost = _rul(t, eol, 0.0) if t >= 600 else None
        snaps.append(
            {
                "t_s": float(t),
                "members": {
                    "mount_left": {
                        "failure_modes": {
                            "mount_left.lost_motion": {"rul_h": lost},
                            "mount_left.wear": {"rul_h": wear},
                        }
                    }
                },
            }
        )
    c = SimpleNamespace(fault_kind="mount_wear", target="mount_left")
    o = {"eol_s": eol, "onset_s": onset, "snapshots": snaps}
    opt = ScoringOptions()
    res = sc._rul_scores([(c, o)], opt)["by_kind"]["mount_wear"]
    assert res["first_mode"] == {"wear": 1}
    assert (res["cases"], res["with_prediction"]) == (1, 1)
    assert all(v == {"evaluated": 1, "passed": 0} for v in res["lambda"].values())
    lost = res["by_failure_mode"]["lost_motion"]
    assert all(v == {"evaluated": 1, "passed": 1} for v in lost["lambda"].values())
    assert res["by_failure_mode"]["wear"]["lambda"] == res["lambda"]
    # a case of the single-indicator records: its one rul_h is the band displacement's
    old = {
        "eol_s": eol,
        "onset_s": onset,
        "snapshots": [
            {
                "t_s": s["t_s"],
                "members": {
                    "mount_left": {
                        "rul_h": s["members"]["mount_left"]["failure_modes"][
                            "mount_left.lost_motion"
                        ]["rul_h"]
                    }
                },
            }
            for s in snaps
        ],
    }
    res2 = sc._rul_scores([(c, old)], opt)["by_kind"]["mount_wear"]
    assert res2["first_mode"] == {"wear": 1}
    assert all(v == {"evaluated": 1, "passed": 1} for v in res2["lambda"].values())
    # no prediction at all
    none = {
        "eol_s": eol,
        "onset_s": onset,
        "snapshots": [
            {
                "t_s": 60.0,
                "members": {"mount_left": {"failure_modes": {"mount_left.wear": {"rul_h": None}}}},
            }
        ],
    }
    res3 = sc._rul_scores([(c, none)], opt)["by_kind"]["mount_wear"]
    assert (res3["cases"], res3["with_prediction"], res3["first_mode"]) == (1, 0, {})


# ------------------------------------------------------------------------------------------
# The smoke campaign's records and summary
# ------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_smoke_records_and_summary_use_every_failure_mode(smoke_reference):
    """The stored records hold a margin per failure mode against the threshold of the last
    snapshot's same mode, and the summary's bearing ROC is re-derived from them."""
    import json

    from articulation.campaigns.runner import CampaignStore
    from articulation.campaigns.spec import case_from_dict

    d, _ = smoke_reference
    store = CampaignStore(d)
    recs = [store.case_record(p.stem) for p in sorted((d / "cases").glob("*.json"))]
    pos, neg = [], []
    for r in recs:
        o = r["result"]
        last = o["snapshots"][-1]["members"]
        assert set(o["margins"]["bearing"]) == {"bearing.wear", "bearing.play"}
        assert set(o["margins"]["mount_left"]) == {"mount_left.wear", "mount_left.lost_motion"}
        for m, fms in o["margins"].items():
            assert set(fms) == set(last[m]["failure_modes"])
            for fm, e in fms.items():
                assert e["warning_threshold"] == last[m]["failure_modes"][fm]["limits"]["warning"]
                assert e["n_valid_pre"] + e["n_valid_post"] <= e["n_windows"]
        c = case_from_dict(r["case"])

        def best(phase, o=o):
            vals = [
                e[phase]["5"]
                for fm, e in o["margins"]["bearing"].items()
                if e[phase]["5"] is not None
            ]
            return max(vals, default=-math.inf)

        if c.nominal:
            neg.append(max(best("pre"), best("post")))
        elif c.fault_kind == "bearing_play":
            pos.append(best("post"))
    summary = json.loads((d / "summary.json").read_text())
    curve = summary["roc"]["curves"]["bearing_play"]
    assert curve["failure_modes"] == ["wear", "play"] and curve["member_kind"] == "bearing"
    want = sc.roc_points(pos, neg, curve["thresholds"])
    assert (curve["tpr"], curve["fpr"], curve["auc"]) == (want["tpr"], want["fpr"], want["auc"])
    assert "faulted member kind" in summary["roc"]["note"]
    page = (d / "report.html").read_text()
    assert "failure modes in the score" in page and "wear + play" in page
