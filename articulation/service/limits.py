"""A bound on how many batches are decoded and processed at once (no FastAPI here).

Each batch in flight holds its body, its decoded samples and the monitor's working memory, so
the ingest memory grows with the number of batches being worked on, not with the number of
connections. :class:`DecodeSlots` is an asyncio semaphore over the decode + ingest step of the
HTTP route and the WebSocket (``Settings.max_concurrent_decodes`` permits); a batch that finds
no free slot within ``Settings.decode_wait_s`` is refused with :class:`DecodeBusyError` (503,
``Retry-After``), so waiters cannot pile up without bound either.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import TYPE_CHECKING, Any

from articulation.service.problems import UnavailableError

if TYPE_CHECKING:
    from articulation.service.config import Settings

__all__ = ["DecodeBusyError", "DecodeSlots", "decode_slots"]


class DecodeBusyError(UnavailableError):
    """No decode slot became free in time; retry after ``retry_after_s`` s."""

    retry_after_s = 1


class DecodeSlots:
    """At most ``permits`` batches decoded and processed at once, a waiter gives up after
    ``wait_s`` s. Made and used in one event loop (the server's)."""

    def __init__(self, permits: int, wait_s: float) -> None:
        self.permits = int(permits)
        self.wait_s = float(wait_s)
        self._free = asyncio.Semaphore(self.permits)
        self.loop = asyncio.get_running_loop()
        self.busy_refusals = 0

    @contextlib.asynccontextmanager
    async def slot(self) -> AsyncIterator[None]:
        """Hold one slot for the body of the ``async with``.

        Raises
        ------
        DecodeBusyError
            No slot became free within ``wait_s``.
        """
        try:
            async with asyncio.timeout(self.wait_s):
                await self._free.acquire()
        except TimeoutError:
            self.busy_refusals += 1
            raise DecodeBusyError(
                f"all {self.permits} decode slots (max_concurrent_decodes) stayed busy for "
                f"decode_wait_s ({self.wait_s:g} s); retry later"
            ) from None
        try:
            yield
        finally:
            self._free.release()


def decode_slots(state: Any, settings: Settings) -> DecodeSlots:
    """The app's :class:`DecodeSlots`, made on first use from ``settings`` in the running
    event loop (one coroutine runs at a time, so two requests cannot both make one; an app
    served again in another loop, as tests do, gets new ones)."""
    slots = getattr(state, "decode_slots", None)
    if slots is None or slots.loop is not asyncio.get_running_loop():
        slots = DecodeSlots(settings.max_concurrent_decodes, settings.decode_wait_s)
        state.decode_slots = slots
    return slots
