"""The package's exception hierarchy: a small tree on built-in exceptions.

Every message names the argument, what was expected and what was found, e.g.
``"dt_s must be positive, was -0.01"``.
"""


class ArticulationError(Exception):
    """Base of every exception raised on purpose by this package."""


class ParameterError(ArticulationError, ValueError):
    """A parameter or argument has an invalid value (sign, range, unknown name)."""


class DimensionError(ArticulationError, ValueError):
    """An array has the wrong shape or length."""


class ConfigError(ArticulationError, ValueError):
    """A configuration file or specification cannot be used."""


class DataError(ArticulationError, ValueError):
    """Input data (a batch, a stream, a stored file) is malformed or inconsistent."""


class SizeLimitError(DataError):
    """Input data is, or would decode to, more than a size limit allows (e.g. a compressed
    batch that would expand past the decoded-size limit)."""


class SimulationError(ArticulationError, RuntimeError):
    """A simulation could not proceed (non-finite state, solver failure)."""


class StateError(ArticulationError, RuntimeError):
    """An operation is not allowed in the object's current state (e.g. an alarm transition)."""
