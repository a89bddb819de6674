"""Values the teacher's cues compute once per scenario world (bar footprints, overhead boxes, detour plans)."""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

from quadinspect.sim.world import World

T = TypeVar("T")


class WorldCache(Generic[T]):
    """``get(world, make, *key)``: ``make(world)`` computed on the first call for that world (and key),
    reused after.

    Keyed by ``id(world)`` and checked by identity, since a freed world's id can be handed to a new one;
    emptied once it holds ``limit`` entries, because worlds come and go with the scenario pool."""

    def __init__(self, limit: int = 4096):
        self.limit = limit
        self._d: dict[tuple, tuple[World, T]] = {}

    def get(self, world: World, make: Callable[[World], T], *key: Hashable) -> T:
        k = (id(world), *key)
        hit = self._d.get(k)
        if hit is None or hit[0] is not world:
            if len(self._d) >= self.limit:
                self._d.clear()
            hit = self._d[k] = (world, make(world))
        return hit[1]

    def __len__(self) -> int:
        return len(self._d)
