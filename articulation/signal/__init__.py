"""Signal processing: streams to estimates, health and alarms.

Not the standard library's ``signal``: import as ``from articulation.signal import fusion``.
"""
