"""What the package keeps between calls, and by what: one bounded, thread-safe cache type and the content
keys it is looked up by.

Every result kept is kept by what it was computed from, written out: a robot by
:func:`fingerprint` of its whole description (:attr:`~workbench.model.robot.RobotModel.key`), joint angles
by their bytes, a path by its robot and waypoints, a scene and a soil by their (hashable) values. No key is
an object's identity, so an entry is found again by an equal robot or request, never by a new object that
happens to take a freed one's place, and nothing needs invalidating: a changed input is a different key.
Each cache is bounded, by entries or bytes, and forgets its least recently used entry first:

- link frames of recent joint-angle sets: 16 MB (:mod:`workbench.model.kinematics`);
- a robot's planar reduction and the machine made from an arm: 16 robots each
  (:mod:`workbench.model.kinematics`, :mod:`workbench.model.robot`);
- per path, the joint path, its rows' material on the grid, its clearance and the task's references:
  16, 16, 64 and 64 (:mod:`workbench.planner.caches`; ``clear()`` there is a cold start);
- the soil's resistance per metre of depth: 32 cuts (:mod:`workbench.model.soil`, ``functools.lru_cache``
  on its hashable soil, width and rake);
- in the workbench, the last 8 outcomes and 24 analysis fronts, by the request's JSON
  (:mod:`workbench.app.replanner`, :mod:`workbench.app.analysis`).
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from pathlib import PurePath
from typing import Generic, TypeVar

import numpy as np

V = TypeVar("V")


class LruCache(Generic[V]):
    """The ``size`` most recently used results by key, and with ``max_bytes`` (and ``nbytes``, the bytes of
    a result) no more than that many bytes; a result larger than that is handed out, not kept. Thread-safe;
    a miss computes outside the lock (two threads may both compute one key: the results are equal)."""

    def __init__(self, size: int = 64, max_bytes: int | None = None, nbytes: Callable[[V], int] | None = None) -> None:
        if (max_bytes is None) != (nbytes is None):
            raise ValueError("max_bytes and nbytes go together")
        self._items: OrderedDict[Hashable, V] = OrderedDict()
        self._size = size
        self._max_bytes = max_bytes
        self._nbytes = nbytes
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: Hashable, compute: Callable[[], V]) -> V:
        """The result kept for ``key``, or ``compute()`` kept for it."""
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        value = compute()
        size = 0 if self._nbytes is None else self._nbytes(value)
        if self._max_bytes is not None and size > self._max_bytes:
            return value
        with self._lock:
            if key in self._items:  # another thread's, meanwhile
                self._bytes -= self._weight(self._items.pop(key))
            self._items[key] = value
            self._bytes += size
            while len(self._items) > self._size or (self._max_bytes is not None and self._bytes > self._max_bytes):
                self._bytes -= self._weight(self._items.popitem(last=False)[1])
        return value

    def _weight(self, value: V) -> int:
        return 0 if self._nbytes is None else self._nbytes(value)

    def __len__(self) -> int:
        return len(self._items)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self._bytes = 0


def fingerprint(value: object) -> str:
    """A digest (32 hex digits) of ``value``'s content: equal content, equal digest.

    Dataclasses by their class and fields (cached properties aside), arrays by dtype, shape and bytes,
    sequences, mappings (by sorted key), numbers, strings, paths, enums and None by value.

    Raises:
        TypeError: a value of a kind not listed (so that no part of a description is silently left out).
    """
    h = hashlib.blake2b(digest_size=16)
    _feed(h, value)
    return h.hexdigest()


def _feed(h, value: object) -> None:
    if value is None or isinstance(value, (bool, int, float, complex, str, bytes, PurePath, enum.Enum)):
        h.update(f"{type(value).__name__}:{value!r};".encode())
    elif isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        h.update(f"array:{a.dtype.str}:{a.shape};".encode())
        h.update(a.data)
    elif isinstance(value, np.generic):
        _feed(h, value.item())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        h.update(f"{type(value).__qualname__}(".encode())
        for f in dataclasses.fields(value):
            h.update(f"{f.name}=".encode())
            _feed(h, getattr(value, f.name))
        h.update(b")")
    elif isinstance(value, (tuple, list)):
        h.update(f"{type(value).__name__}[{len(value)}](".encode())
        for item in value:
            _feed(h, item)
        h.update(b")")
    elif isinstance(value, dict):
        h.update(f"dict[{len(value)}](".encode())
        for k in sorted(value, key=repr):
            _feed(h, k)
            _feed(h, value[k])
        h.update(b")")
    else:
        raise TypeError(f"fingerprint: no content rule for {type(value).__qualname__}")
