"""The one JSON error body of every HTTP answer (``{"error": code, "detail": ...}``).

Its own module so that routes and the application both import it without importing each other.
"""

from __future__ import annotations

from fastapi.responses import JSONResponse

__all__ = ["error_response"]


def error_response(status: int, code: str, detail: str, errors=None, headers=None) -> JSONResponse:
    """The JSON error body every route uses: ``status`` the HTTP status, ``code`` the stable
    slug of :mod:`articulation.service.problems`, ``detail`` what was wrong, ``errors`` the
    validation items (optional)."""
    body = {"error": code, "detail": detail}
    if errors is not None:
        body["errors"] = errors
    return JSONResponse(body, status_code=status, headers=headers)
