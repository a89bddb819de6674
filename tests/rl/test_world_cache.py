from __future__ import annotations

from quadinspect.rl.world_cache import WorldCache
from quadinspect.sim.world import World


def _make(calls: list, value):
    def make(world):
        assert isinstance(world, World)
        calls.append(value)
        return value

    return make


def test_a_value_is_computed_once_per_world_and_key_and_the_cache_empties_at_its_limit():
    a, b = World(), World()
    cache: WorldCache[str] = WorldCache(limit=3)
    calls: list = []
    assert cache.get(a, _make(calls, "a")) == "a"
    assert cache.get(a, _make(calls, "other")) == "a"  # reused: make not called again
    assert cache.get(b, _make(calls, "b")) == "b"
    assert cache.get(a, _make(calls, "a1"), 1.0) == "a1"  # another key of the same world
    assert calls == ["a", "b", "a1"] and len(cache) == 3
    assert cache.get(b, _make(calls, "b2"), 2.0) == "b2"  # the limit reached: emptied, then stored
    assert len(cache) == 1
    assert cache.get(a, _make(calls, "a again")) == "a again"  # computed anew after the clear


def test_an_entry_is_checked_by_identity_not_only_by_id():
    a, b = World(), World()
    cache: WorldCache[str] = WorldCache()
    cache.get(a, lambda w: "a")
    cache._d[(id(b),)] = (a, "stale")  # a freed world's id handed to a new one
    assert cache.get(b, lambda w: "b") == "b"
