"""Service-level error classes and their HTTP mapping (no FastAPI import here).

The library's :mod:`articulation.errors` covers bad data (``DataError``) and refused state
transitions (``StateError``); the service adds the few cases HTTP distinguishes and the library
has no word for: something unknown, a conflict with what was already accepted, an oversized or
mistyped body, missing or insufficient credentials. Every class carries a stable ``code`` that
the JSON error body repeats, so clients can branch on it without parsing messages.
"""

from __future__ import annotations

from articulation.errors import (
    ArticulationError,
    ConfigError,
    DataError,
    DimensionError,
    ParameterError,
    SizeLimitError,
    StateError,
)

__all__ = [
    "AuthenticationError",
    "ConflictError",
    "NotFoundError",
    "PayloadTooLargeError",
    "PermissionDeniedError",
    "ServiceError",
    "UnavailableError",
    "UnsupportedMediaTypeError",
    "http_status_of",
]


class ServiceError(ArticulationError):
    """Base of the service's own errors; ``status`` is the HTTP status, ``code`` the slug."""

    status = 500
    code = "internal_error"


class NotFoundError(ServiceError, LookupError):
    """An unknown vehicle, alarm or indicator."""

    status = 404
    code = "not_found"


class ConflictError(ServiceError, StateError):
    """The request contradicts what was already accepted (e.g. a reused sequence number)."""

    status = 409
    code = "conflict"


class PayloadTooLargeError(ServiceError, SizeLimitError):
    """A body or message above ``Settings.max_body_bytes``."""

    status = 413
    code = "too_large"


class UnsupportedMediaTypeError(ServiceError, DataError):
    """A body whose ``Content-Type`` the route does not take."""

    status = 415
    code = "unsupported_media_type"


class AuthenticationError(ServiceError):
    """No bearer token, or one the store does not know (or has revoked)."""

    status = 401
    code = "unauthorized"


class PermissionDeniedError(ServiceError):
    """A valid token whose role or vehicle list does not cover the request."""

    status = 403
    code = "forbidden"


class UnavailableError(ServiceError):
    """The service cannot answer now (store closed, monitor not restorable)."""

    status = 503
    code = "unavailable"


def http_status_of(exc: BaseException) -> tuple[int, str]:
    """HTTP status and error code for an exception raised while serving a request.

    Library errors map as: ``SizeLimitError`` -> 413 (``too_large``), other
    ``DataError``/``DimensionError``/``ParameterError`` -> 422 (``invalid_input``),
    ``StateError`` -> 409 (``conflict``), ``ConfigError`` -> 500; anything else is a 500.
    """
    if isinstance(exc, ServiceError):
        return exc.status, exc.code
    if isinstance(exc, SizeLimitError):
        return 413, "too_large"
    if isinstance(exc, StateError):
        return 409, "conflict"
    if isinstance(exc, (DataError, DimensionError, ParameterError)):
        return 422, "invalid_input"
    if isinstance(exc, ConfigError):
        return 500, "config_error"
    return 500, "internal_error"
