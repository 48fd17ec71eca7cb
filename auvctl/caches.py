"""Process-wide caches, bounded and clearable in one place.

Building a closed loop (symbolic step, generated C, loaded library), a linearisation or a
filter bank costs seconds; a study reuses them across runs of one scenario family. Every such
cache is a :class:`Cache`: least-recently-used with a bound, registered by name, so that
:func:`clear_caches` empties all of them (a notebook sweep over gains would otherwise keep one
compiled loop per point for the life of the kernel).

Keys are structural: what a cached object's construction depends on, defined once next to
that construction (e.g. :func:`auvctl.simulator.loop_key`). A key keeps its function objects
alive, so a later function can never reuse the id of a collected one.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Callable

__all__ = ["Cache", "clear_caches", "cache_sizes", "on_clear"]

_REGISTRY: dict = {}
_CLEARERS: list = []          # functools.lru_cache's cache_clear of bounded memo functions


class Cache:
    """A named least-recently-used cache of at most ``maxsize`` entries.

    Parameters
    ----------
    name : str
        Unique name (shown by :func:`cache_sizes`).
    maxsize : int
        Entries kept; the least recently used one is dropped beyond it.
    """

    def __init__(self, name: str, maxsize: int) -> None:
        if name in _REGISTRY:
            raise ValueError(f"a cache named {name!r} exists already")
        self.name, self.maxsize = name, int(maxsize)
        self._data: OrderedDict = OrderedDict()
        _REGISTRY[name] = self

    def contains(self, key) -> bool:
        return key in self._data

    def get(self, key, make: Callable[[], object]):
        """The entry for ``key``, made by ``make()`` on a miss."""
        if key in self._data:
            self._data.move_to_end(key)
            return self._data[key]
        value = make()
        self._data[key] = value
        while len(self._data) > self.maxsize:
            self._data.popitem(last=False)
        return value

    def clear(self) -> None:
        self._data.clear()

    def __len__(self) -> int:
        return len(self._data)


def on_clear(cached):
    """Register a ``functools.lru_cache``-wrapped function so that :func:`clear_caches`
    empties it too; returns it (usable as a decorator above ``@lru_cache``)."""
    _CLEARERS.append(cached.cache_clear)
    return cached


def clear_caches() -> None:
    """Empty every cache of auvctl (compiled loops stay in the on-disk cache and reload
    quickly)."""
    for cache in _REGISTRY.values():
        cache.clear()
    for clear in _CLEARERS:
        clear()


def cache_sizes() -> dict:
    """``{name: (entries, maxsize)}`` of every registered cache."""
    return {name: (len(c), c.maxsize) for name, c in _REGISTRY.items()}
