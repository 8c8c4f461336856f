"""Named random streams: one ``SeedSequence(seed)`` per run, one stream per model.

A stream's key is derived from its name, not from the order streams are asked
for, so adding a sensor or changing one model's parameters never shifts
another model's draws.
"""

from __future__ import annotations

import zlib

import numpy as np


class Streams:
    def __init__(self, seed: int) -> None:
        self.seed = seed
        self._cache: dict[str, np.random.Generator] = {}

    @staticmethod
    def key(name: str) -> tuple[int, ...]:
        """The spawn key of stream ``name``: with the seed, all a remote process needs to rebuild it."""
        return tuple(zlib.crc32(part.encode()) for part in name.split("/"))

    def get(self, name: str) -> np.random.Generator:
        """The generator for ``name`` (e.g. ``"placement"``, ``"robot/3/proximity"``)."""
        if name not in self._cache:
            self._cache[name] = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=self.key(name)))
        return self._cache[name]


class NormalDraws:
    """Standard normal draws from a generator that nothing else draws from, taken from blocks drawn ahead.

    numpy's ``standard_normal(n)`` fills its n values one after another from the stream (the ziggurat keeps
    nothing between values), so k values and then m values taken from a block are the floats
    ``standard_normal(k)`` and then ``standard_normal(m)`` would give (tested). A robot's sensors draw a
    few values every tick, where the call cost 2 us and a slice of the block costs 0.8 us. The generator
    ends a run further along its stream than the draws used: nothing reads it after them."""

    BLOCK = 512

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.block = np.zeros(0)
        """The values drawn ahead (``reserve``'s are in it)."""
        self._at = 0

    def take(self, n: int) -> np.ndarray:
        at = self.reserve(n)
        return self.block[at:at + n]

    def reserve(self, n: int) -> int:
        """Take ``n`` values without slicing them out: they are ``block[at:at + n]`` for the ``at`` returned,
        until the next call (a compiled caller reads them there: a slice cost a third of a take)."""
        at = self._at
        if at + n > len(self.block):
            self.block = np.concatenate([self.block[at:], self.rng.standard_normal(max(self.BLOCK, n))])
            at = 0
        self._at = at + n
        return at
