"""Per-link and per-node random offsets that do not depend on the order of traffic.

Static shadowing must be the same every time a link is used and must not
shift when another link is used first; so each value is derived from the
run's seed and the link's endpoints (a counter-based draw), not pulled from a
shared stream.
"""

from __future__ import annotations

import math

import numpy as np

from radio import links_compiled


def keyed_normal(seed: int, *key: int) -> float:
    """A standard normal determined by ``seed`` and ``key`` alone."""
    a, b = np.random.SeedSequence(seed, spawn_key=tuple(k & 0xFFFFFFFF for k in key)).generate_state(2)
    return _box_muller(int(a), int(b))


def _box_muller(a: int, b: int) -> float:
    u1 = (a + 1) / 4294967297.0  # in (0, 1)
    u2 = b / 4294967296.0
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(math.tau * u2)


# numpy's SeedSequence (O'Neill's seed_seq_fe with a pool of 4 words), in uint32 arithmetic
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R, _MASK = 0xCA01F9DD, 0x4973F715, 0xFFFFFFFF


class KeyedStates:
    """``SeedSequence(seed, spawn_key=(tag, a, b)).generate_state(2)`` for whole arrays of (a, b) at once.

    A link's shadowing is drawn from its endpoints' ids with SeedSequence (order-free and
    seeded); at 10,000 robots a frame has thousands of links, and one SeedSequence each costs
    microseconds. The seed's part of the pool is the same for every key, so it is mixed once
    here; only the three key words are mixed per link, in numpy. Equal to SeedSequence bit
    for bit (tested).
    """

    def __init__(self, seed: int) -> None:
        words = []
        while seed > 0:
            words.append(seed & _MASK)
            seed >>= 32
        words = (words or [0]) + [0] * max(0, 4 - len(words or [0]))  # padded to the pool (a spawn key follows)
        self.hash_const = _INIT_A
        pool = [self._hashmix(words[i]) for i in range(4)]
        for src in range(4):
            for dst in range(4):
                if src != dst:
                    pool[dst] = self._mix(pool[dst], self._hashmix(pool[src]))
        for extra in words[4:]:
            for dst in range(4):
                pool[dst] = self._mix(pool[dst], self._hashmix(extra))
        self.pool = pool
        # the constants the three key words will be hashed with, in order
        self.key_consts = []
        for _ in range(3 * 4):
            self.key_consts.append(self.hash_const)
            self.hash_const = (self.hash_const * _MULT_A) & _MASK

    def _hashmix(self, value: int) -> int:
        value ^= self.hash_const
        self.hash_const = (self.hash_const * _MULT_A) & _MASK
        value = (value * self.hash_const) & _MASK
        return value ^ (value >> 16)

    @staticmethod
    def _mix(x: int, y: int) -> int:
        r = (_MIX_L * x - _MIX_R * y) & _MASK
        return r ^ (r >> 16)

    def states(self, tag: int, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The two state words of every key (tag, a[i], b[i]), as uint32 arrays (arithmetic wraps as in C)."""
        consts = iter(self.key_consts)
        pool = list(self.pool)
        for dst in range(4):  # the tag is one word for all keys: mix it in plain ints
            h = next(consts)
            value = ((tag & _MASK) ^ h) * ((h * _MULT_A) & _MASK) & _MASK
            pool[dst] = self._mix(pool[dst], value ^ (value >> 16))
        if links_compiled.enabled:  # the same arithmetic, link by link in one compiled loop
            return links_compiled.states(pool, self.key_consts[4:], a, b)
        n = len(a)
        pool = [np.full(n, v, np.uint32) for v in pool]
        mix_l, mix_r, shift = np.uint32(_MIX_L), np.uint32(_MIX_R), np.uint32(16)
        for word in (np.asarray(a).astype(np.uint32), np.asarray(b).astype(np.uint32)):  # low 32 bits
            for dst in range(4):
                h = next(consts)
                value = (word ^ np.uint32(h)) * np.uint32((h * _MULT_A) & _MASK)
                value ^= value >> shift
                mixed = mix_l * pool[dst] - mix_r * value
                pool[dst] = mixed ^ (mixed >> shift)
        out, h = [], _INIT_B
        for i in range(2):
            value = pool[i] ^ np.uint32(h)
            h = (h * _MULT_B) & _MASK
            value = value * np.uint32(h)
            out.append(value ^ (value >> shift))
        return out[0], out[1]

    def normals(self, tag: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``keyed_normal(seed, tag, a[i], b[i])`` for every i, in numpy: to the last bit for most values;
        numpy's log and cos differ from math's in the last bit for about 0.2 % of them (AVX-512)."""
        s1, s2 = self.states(tag, a, b)
        u1 = (s1.astype(float) + 1) / 4294967297.0
        u2 = s2.astype(float) / 4294967296.0
        return np.sqrt(-2.0 * np.log(u1)) * np.cos(math.tau * u2)


class Shadowing:
    def __init__(self, seed: int, sigma_db: float, symmetric: bool, board_sigma_db: float = 0.0) -> None:
        self.seed, self.sigma_db, self.symmetric, self.board_sigma_db = seed, sigma_db, symmetric, board_sigma_db
        self._boards: dict[int, float] = {}
        self._keyed = KeyedStates(seed)

    def link_db(self, source: int, receiver: int) -> float:
        """Static shadowing gain (dB, positive is a stronger signal) on the link."""
        return float(self.links_db(source, [receiver])[0])

    def links_db(self, source: int, receivers: list[int] | np.ndarray) -> np.ndarray:
        """``link_db(source, r)`` for every receiver r, drawn in one batch (nothing is kept: at 10,000
        nodes there are 50 million links)."""
        return self.links_between_db(np.full(len(receivers), source, np.int64), receivers)

    def links_between_db(self, sources: np.ndarray, receivers: list[int] | np.ndarray) -> np.ndarray:
        """``link_db(sources[i], receivers[i])`` for every i, in one batch (each value depends on its link's
        two ends only, so any batch gives the same values)."""
        if not self.sigma_db:
            return np.zeros(len(receivers))
        r, s = np.asarray(receivers, np.int64), np.asarray(sources, np.int64)
        a, b = (np.minimum(r, s), np.maximum(r, s)) if self.symmetric else (s, r)
        return self.sigma_db * self._keyed.normals(1, a, b)

    def board_db(self, node: int) -> float:
        """Per-board offset, applied to both the node's transmit power and its receiver."""
        if node not in self._boards:
            self._boards[node] = self.board_sigma_db * keyed_normal(self.seed, 2, node) if self.board_sigma_db else 0.0
        return self._boards[node]
