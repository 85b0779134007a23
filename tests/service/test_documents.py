"""The service's documents of the monitor's typed results: every field, in the stored order,
unknown numbers null, hours at the edge; a real monitor's documents fit the API schemas."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from articulation.service.documents import angle_document, health_document, indicator_document
from articulation.service.schemas import AngleOut, HealthOut
from articulation.signal.angle_faults import (
    GyroFault,
    GyroStatus,
    GyroUnit,
    PrimaryFault,
    PrimaryStatus,
    Source,
)
from articulation.signal.health import HealthState
from articulation.signal.monitor import VehicleMonitor
from articulation.signal.reports import (
    BaselineProgress,
    Commissioning,
    CommissioningState,
    ComponentHealth,
    FailureModeHealth,
    FusedAngleReading,
    HealthReport,
    IndicatorHealth,
    IndicatorLimits,
    IndicatorSeries,
    RemainingLife,
    SensorHealth,
    TeachInEnd,
    ValveHealth,
)
from articulation.signal.valves import ValveState


def _report() -> HealthReport:
    member = ComponentHealth(
        "bearing",
        HealthState.WARNING,
        math.nan,
        {
            "bearing.wear": FailureModeHealth(
                HealthState.WARNING, 0.25, {"warning": True, "action": False, "stop": False}
            ),
            "bearing.play": FailureModeHealth(
                HealthState.UNKNOWN, math.nan, {"warning": False, "action": False, "stop": False}
            ),
        },
        (
            IndicatorHealth(
                "bearing.displacement_m",
                "m",
                2e-5,
                12.0,
                True,
                IndicatorLimits(1e-5, 2e-5, math.inf, 1e-3),
                1e-9,
                RemainingLife(3600.0, 7200.0, math.inf),
            ),
            IndicatorHealth(
                "bearing.impact_kurtosis",
                "1",
                math.nan,
                math.nan,
                False,
                IndicatorLimits(math.nan, math.nan, math.nan, 90.0),
            ),
        ),
    )
    valve = ValveHealth(
        "valve",
        HealthState.WARNING,
        None,
        {
            "valve_left.stuck_open": FailureModeHealth(HealthState.OK, None, {}),
            "valve_left.sluggish": FailureModeHealth(HealthState.WARNING, None, {}),
        },
        (
            IndicatorHealth("valve_left.gain", "-", 0.9, 11.0, True),
            IndicatorHealth("valve_left.offset_pa", "Pa", math.nan, 11.0, False),
        ),
        diagnosis=ValveState.SLUGGISH,
    )
    return HealthReport(
        "bus-1",
        None,
        {
            "bearing": member,
            "valve_left": valve,
            "acc_bearing_front": SensorHealth("sensor", HealthState.ACTION, None, {}, (), "stuck"),
            "imu_front": SensorHealth("sensor", HealthState.ACTION, None, {}, (), GyroFault.BIAS),
            "imu_rear": SensorHealth("sensor", HealthState.OK, None, {}, ()),
            "angle_primary": SensorHealth(
                "sensor", HealthState.WARNING, None, {}, (), PrimaryFault.DRIFT
            ),
        },
        True,
        Commissioning(
            CommissioningState.TEACH_IN,
            3.0,
            {
                "bearing.displacement_m": BaselineProgress(
                    "bearing", True, 600, 600, 120, 640.0, 7200.0, TeachInEnd.SAMPLES, 643.0, 3, 3
                ),
                "bearing.impact_kurtosis": BaselineProgress(
                    "bearing", False, 4, 20, 10, 30.5, math.inf, TeachInEnd.SAMPLES, math.nan, 1, 3
                ),
                "mount_left.impact_kurtosis": BaselineProgress(
                    "mount_left", False, 0, 20, 10, math.nan, 3600.0, None, math.nan
                ),
            },
        ),
    )


def test_health_document_has_every_field_in_order_with_nulls_and_hours():
    doc = health_document(_report())
    unknown = {"warning": False, "action": False, "stop": False}
    assert doc == {
        "vehicle_id": "bus-1",
        "t_s": None,
        "commissioning": {
            "state": "teach_in",
            "since_s": 3.0,
            "indicators": {
                "bearing.displacement_m": {
                    "component": "bearing",
                    "complete": True,
                    "samples": 600,
                    "samples_needed": 600,
                    "min_samples": 120,
                    "elapsed_s": 640.0,
                    "duration_s": 7200.0,
                    "ends_by": "samples",
                    "t_learnt_s": 643.0,
                    "periods": 3,
                    "periods_needed": 3,
                },
                "bearing.impact_kurtosis": {
                    "component": "bearing",
                    "complete": False,
                    "samples": 4,
                    "samples_needed": 20,
                    "min_samples": 10,
                    "elapsed_s": 30.5,
                    "duration_s": None,
                    "ends_by": "samples",
                    "t_learnt_s": None,
                    "periods": 1,
                    "periods_needed": 3,
                },
                "mount_left.impact_kurtosis": {
                    "component": "mount_left",
                    "complete": False,
                    "samples": 0,
                    "samples_needed": 20,
                    "min_samples": 10,
                    "elapsed_s": None,
                    "duration_s": 3600.0,
                    "ends_by": None,
                    "t_learnt_s": None,
                    "periods": 1,
                    "periods_needed": 1,
                },
            },
        },
        "components": {
            "bearing": {
                "kind": "bearing",
                "state": "warning",
                "event_state": None,
                "failure_modes": {
                    "bearing.wear": {
                        "state": "warning",
                        "event_state": 0.25,
                        "threshold_met": {"warning": True, "action": False, "stop": False},
                    },
                    "bearing.play": {
                        "state": "unknown",
                        "event_state": None,
                        "threshold_met": unknown,
                    },
                },
                "indicators": [
                    {
                        "name": "bearing.displacement_m",
                        "unit": "m",
                        "value": 2e-5,
                        "t_s": 12.0,
                        "valid": True,
                        "limits": {"warning": 1e-5, "action": 2e-5, "stop": None, "cap": 1e-3},
                        "trend_per_h": 1e-9 * 3600.0,
                        "rul_h": {"p5": 1.0, "p50": 2.0, "p95": None},
                    },
                    {
                        "name": "bearing.impact_kurtosis",
                        "unit": "1",
                        "value": None,
                        "t_s": None,
                        "valid": False,
                        "limits": {"warning": None, "action": None, "stop": None, "cap": 90.0},
                        "trend_per_h": None,
                        "rul_h": None,
                    },
                ],
            },
            "valve_left": {
                "kind": "valve",
                "state": "warning",
                "event_state": None,
                "failure_modes": {
                    "valve_left.stuck_open": {
                        "state": "ok",
                        "event_state": None,
                        "threshold_met": {},
                    },
                    "valve_left.sluggish": {
                        "state": "warning",
                        "event_state": None,
                        "threshold_met": {},
                    },
                },
                "diagnosis": "sluggish",
                "indicators": [
                    {
                        "name": "valve_left.gain",
                        "unit": "-",
                        "value": 0.9,
                        "t_s": 11.0,
                        "valid": True,
                        "limits": {},
                        "trend_per_h": None,
                        "rul_h": None,
                    },
                    {
                        "name": "valve_left.offset_pa",
                        "unit": "Pa",
                        "value": None,
                        "t_s": 11.0,
                        "valid": False,
                        "limits": {},
                        "trend_per_h": None,
                        "rul_h": None,
                    },
                ],
            },
            "acc_bearing_front": {
                "kind": "sensor",
                "state": "action",
                "event_state": None,
                "failure_modes": {},
                "indicators": [],
                "fault": "stuck",
            },
            "imu_front": {
                "kind": "sensor",
                "state": "action",
                "event_state": None,
                "failure_modes": {},
                "indicators": [],
                "fault": "bias",
            },
            "imu_rear": {
                "kind": "sensor",
                "state": "ok",
                "event_state": None,
                "failure_modes": {},
                "indicators": [],
                "fault": None,
            },
            "angle_primary": {
                "kind": "sensor",
                "state": "warning",
                "event_state": None,
                "failure_modes": {},
                "indicators": [],
                "fault": "drift",
            },
        },
        "emergency": True,
        "overall": "stop",  # the emergency, though no component is worse than warning
    }
    # the stored order: a valve's diagnosis before its indicators, a sensor's fault last
    assert list(doc["components"]["valve_left"])[-2:] == ["diagnosis", "indicators"]
    assert list(doc["components"]["imu_rear"])[-1] == "fault"
    assert "fault" not in doc["components"]["bearing"]
    json.dumps(doc, allow_nan=False)  # plain JSON, nothing non-finite left
    HealthOut.model_validate(doc)


def _with_states(report: HealthReport, emergency: bool, **states: HealthState) -> HealthReport:
    comps = {
        cid: dataclasses.replace(c, state=states.get(cid, HealthState.UNKNOWN))
        for cid, c in report.components.items()
    }
    return dataclasses.replace(report, components=comps, emergency=emergency)


def test_the_overall_state_is_the_worst_known_component_state_or_stop_in_an_emergency():
    r = _report()
    ids = list(r.components)
    assert len(ids) >= 3
    a, b = ids[0], ids[-1]
    cases = [
        ({}, False, "unknown"),  # nothing known: unknown
        ({a: HealthState.OK}, False, "ok"),  # unknown counts as no information, not as worse
        ({a: HealthState.OK, b: HealthState.ACTION}, False, "action"),
        ({a: HealthState.STOP, b: HealthState.WARNING}, False, "stop"),
        ({a: HealthState.OK}, True, "stop"),  # the emergency overrides
        ({}, True, "stop"),
    ]
    for states, emergency, want in cases:
        report = _with_states(r, emergency, **states)
        assert report.overall.label == want, (states, emergency)
        doc = health_document(report)
        assert doc["overall"] == want and list(doc)[-2:] == ["emergency", "overall"]
        assert HealthOut.model_validate(doc).overall == want


def test_a_health_stored_before_the_overall_state_still_fits_the_schema():
    doc = health_document(_report())
    del doc["overall"]
    assert HealthOut.model_validate(doc).overall is None


def test_angle_document_names_the_verdicts_and_is_unknown_without_a_reading():
    reading = FusedAngleReading(
        12.5,
        0.1,
        0.002,
        -0.01,
        (Source.PRIMARY, Source.GYRO),
        PrimaryStatus.SUSPECT,
        PrimaryFault.NONE,
        GyroStatus.FAILED,
        GyroFault.STUCK,
        (GyroUnit.REAR,),
    )
    assert angle_document(reading) == {
        "t_s": 12.5,
        "angle_rad": 0.1,
        "sigma_rad": 0.002,
        "rate_radps": -0.01,
        "trusted_sources": ["primary", "gyro"],
        "primary_status": "suspect",
        "primary_fault": "none",
        "gyro_status": "failed",
        "gyro_fault": "stuck",
        "gyro_units": ["rear"],
    }
    assert angle_document(None) == {
        "t_s": None,
        "angle_rad": None,
        "sigma_rad": None,
        "rate_radps": None,
        "trusted_sources": [],
        "primary_status": "unknown",
        "primary_fault": None,
        "gyro_status": "unknown",
        "gyro_fault": None,
        "gyro_units": [],
    }
    AngleOut.model_validate(angle_document(reading))


def test_indicator_document_keeps_the_arrays():
    t, v, ok = np.array([1.0, 2.0]), np.array([np.nan, 3.0]), np.array([False, True])
    doc = indicator_document(IndicatorSeries("m.displacement_m", "m", t, v, ok))
    assert list(doc) == ["name", "unit", "t_s", "values", "valid"]
    assert doc["t_s"] is t and doc["values"] is v and doc["valid"] is ok


def test_a_new_monitors_documents_fit_the_schemas():
    mon = VehicleMonitor("bus-1")
    doc = health_document(mon.health())
    out = HealthOut.model_validate(doc)
    assert out.t_s is None and set(out.components) == set(doc["components"])
    order = ["unknown", "ok", "warning", "action", "stop"]
    worst = max((c["state"] for c in doc["components"].values()), key=order.index)
    assert out.overall == worst and not doc["emergency"]
    assert doc["components"]["angle_primary"] == {
        "kind": "sensor",
        "state": "unknown",
        "event_state": None,
        "failure_modes": {},
        "indicators": [],
        "fault": None,
    }
    # registered, nothing received: in teach-in, nothing collected, no start yet
    assert out.commissioning is not None and out.commissioning.state == "teach_in"
    assert doc["commissioning"]["since_s"] is None
    assert set(doc["commissioning"]["indicators"]) == {
        i["name"] for c in doc["components"].values() for i in c["indicators"]
    }
    assert all(p["samples"] == 0 for p in doc["commissioning"]["indicators"].values())
    bearing = doc["components"]["bearing"]
    assert list(bearing["failure_modes"]) == ["bearing.wear", "bearing.play"]
    assert all(ind["limits"]["warning"] is None for ind in bearing["indicators"])
    assert angle_document(mon.fused_angle())["primary_status"] == "unknown"
