"""A debounced action: run it once, ``delay_s`` after the last of a burst of pokes (on a timer thread).

The workbench writes the planned request back into every tab's widgets after the
updates from pages stop, and again once they have been quiet for longer if that write-back
spared a tab on the crossing bound alone (see :mod:`workbench.app.page_guard`).
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable


class Debounce:
    """``poke()`` (re)starts the countdown; ``action()`` runs when it ends; ``cancel()`` stops a countdown;
    ``close()`` cancels it for good."""

    def __init__(self, delay_s: float, action: Callable[[], None]):
        self.delay_s = delay_s
        self._action = action
        self._lock = threading.Lock()
        self._timer: threading.Timer | None = None
        self._closed = False

    def poke(self) -> None:
        with self._lock:
            if self._closed:
                return
            if self._timer is not None:
                self._timer.cancel()
            self._timer = threading.Timer(self.delay_s, self._run)
            self._timer.daemon = True
            self._timer.start()

    @property
    def pending(self) -> bool:
        """The action is still to run (a poke's countdown is under way or the action is running)."""
        with self._lock:
            return self._timer is not None and self._timer.is_alive()

    def cancel(self) -> None:
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()

    def close(self) -> None:
        with self._lock:
            self._closed = True  # no poke starts a countdown from here on
        self.cancel()

    def _run(self) -> None:
        try:
            self._action()
        except Exception:  # noqa: BLE001 -- a timer thread: never take anything down
            traceback.print_exc()
