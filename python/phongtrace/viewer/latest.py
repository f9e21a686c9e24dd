"""Newest-request-only: the one slot between a socket's messages and its renders.

A request that arrives while another waits replaces it (no queue of stale frames), and an
arrival tells the render in flight to stop: ``flight`` is a ``threading.Event`` the render's
``progress`` callback polls (about 20 times a second), raising :class:`Superseded` once it is set.
One exception: a preview (the camera moving) in flight is not stopped by the next preview. It is
at most one event old, and stopping it would show nothing at all while events come faster than
frames render; the newest preview waits and renders next. Everything here runs on the event
loop's thread except that poll.
"""

from __future__ import annotations

import asyncio
import threading
from typing import Generic, TypeVar

T = TypeVar("T")


class Superseded(Exception):
    """A newer request replaced the one being rendered (or its client went away)."""


def stop_when(flight: threading.Event):
    """A ``progress`` callback that raises :class:`Superseded` once ``flight`` is set."""

    def progress(done: int, total: int) -> None:
        if flight.is_set():
            raise Superseded()

    return progress


class Latest(Generic[T]):
    """The newest request of one client and the stop signal of the renders made for the one before."""

    def __init__(self) -> None:
        self._pending: T | None = None
        self._pending_preview = False
        self._flying_preview = False
        self._ready = asyncio.Event()
        self._flight = threading.Event()
        #: Requests replaced before any render of them started.
        self.replaced = 0
        #: Renders stopped in flight because a newer request came.
        self.cancelled = 0

    def put(self, item: T, preview: bool = False) -> None:
        """Makes ``item`` the newest request, dropping a waiting one and stopping the render in
        flight (unless both it and ``item`` are previews)."""
        if self._pending is not None:
            self.replaced += 1
        self._pending, self._pending_preview = item, preview
        if not (preview and self._flying_preview):
            self._flight.set()
        self._ready.set()

    @property
    def waiting(self) -> bool:
        """Whether a newer request than the one being rendered has come."""
        return self._pending is not None

    async def take(self) -> tuple[T, threading.Event]:
        """Waits for the newest request; returns it with the event that stops its renders."""
        while self._pending is None:
            self._ready.clear()
            await self._ready.wait()
        item, self._pending = self._pending, None
        self._flying_preview = self._pending_preview
        self._flight = threading.Event()
        return item, self._flight

    def stop(self) -> None:
        """Stops the render in flight (the client has gone)."""
        self._flight.set()
