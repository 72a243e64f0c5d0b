"""The one cache facility (workbench/model/memo.py): bounded by entries and bytes, least recently used first
out, and keyed by content, so an equal description finds a result and a changed one does not."""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np
import pytest
from _core import robot

from workbench.model.memo import LruCache, fingerprint
from workbench.model.robot import load_machine, load_robot, machine_of
from workbench.task.scenario import load_scenario


def test_the_least_recently_used_entry_goes_first_and_the_count_holds():
    cache: LruCache[int] = LruCache(3)
    calls = []

    def compute(k):
        return lambda: calls.append(k) or k * 10

    for k in (1, 2, 3):
        assert cache.get(k, compute(k)) == 10 * k
    assert cache.get(1, compute(1)) == 10 and calls == [1, 2, 3]  # a hit, and 1 is now the most recent
    cache.get(4, compute(4))  # 2 goes
    assert len(cache) == 3
    cache.get(2, compute(2))
    assert calls == [1, 2, 3, 4, 2]
    cache.get(1, compute(1))
    assert calls == [1, 2, 3, 4, 2]  # 1 stayed: it was used after 2


@pytest.mark.parametrize("seed", range(5))
def test_a_byte_budget_holds_after_every_insertion_and_counts_what_it_keeps(seed):
    rng = np.random.default_rng(seed)
    cache: LruCache[np.ndarray] = LruCache(1000, max_bytes=10_000, nbytes=lambda a: a.nbytes)
    for k in range(200):
        size = int(rng.integers(1, 2_000))
        got = cache.get(int(rng.integers(0, 50)), lambda: np.zeros(size, np.uint8))
        assert cache._bytes <= 10_000
        assert cache._bytes == sum(a.nbytes for a in cache._items.values())
        assert got.nbytes >= 1
    big = cache.get("big", lambda: np.zeros(20_000, np.uint8))  # more than the budget: handed out, not kept
    assert big.nbytes == 20_000 and "big" not in cache._items
    with pytest.raises(ValueError, match="go together"):
        LruCache(4, max_bytes=10)


def test_threads_asking_for_one_key_get_equal_results_and_the_cache_stays_whole():
    cache: LruCache[tuple[int, ...]] = LruCache(8)
    out: list[tuple[int, ...]] = []

    def ask():
        for k in range(200):
            out.append(cache.get(k % 16, lambda k=k: tuple(range(k % 16))))

    threads = [threading.Thread(target=ask) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert len(out) == 800 and all(v == tuple(range(len(v))) for v in out)
    assert len(cache) == 8


def test_the_robots_key_follows_its_content():
    arm = robot()
    assert load_robot().key == arm.key  # another object, the same description
    assert machine_of(arm).key == load_machine().key != arm.key
    slower = replace(arm.limits, velocity=arm.limits.velocity * 0.9)
    assert replace(arm, limits=slower).key != arm.key
    heavier = replace(arm, links=(replace(arm.links[0], mass=arm.links[0].mass + 1e-9), *arm.links[1:]))
    assert heavier.key != arm.key


def test_a_fingerprint_tells_kinds_orders_and_values_apart_and_refuses_what_it_cannot_read():
    assert fingerprint((1, 2)) != fingerprint((2, 1)) != fingerprint([1, 2])
    assert fingerprint(1) != fingerprint(1.0) != fingerprint("1")
    assert fingerprint({"a": 1, "b": 2}) == fingerprint({"b": 2, "a": 1})
    a = np.arange(6.0)
    assert fingerprint(a) == fingerprint(a.copy()) != fingerprint(a.reshape(2, 3)) != fingerprint(a.astype(np.float32))
    lift = load_scenario("lift")
    assert fingerprint(lift) == fingerprint(load_scenario("lift")) != fingerprint(lift.updated(eta=0.6))
    with pytest.raises(TypeError, match="no content rule for object"):
        fingerprint(object())
