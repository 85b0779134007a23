"""articulation: diagnostics and condition monitoring for the rotary joint of articulated buses.

Subpackages: ``simulator`` (vehicle model, sensors, faults), ``signal`` (estimators, health,
alarms, the per-vehicle monitor), ``service`` (REST + Rerun), ``dashboards`` (views and
reports), ``campaigns`` (simulated fault campaigns). Import them by full name, e.g.
``from articulation.signal import fusion``: the subpackage ``signal`` is not the standard library's.
"""

__version__ = "0.1.0"
