"""``KeyedStates.states`` compiled: SeedSequence's mixing of every link's key, in one loop.

Each sender draws its static shadowing to every node once (up to
``LINK_ROWS_MAX`` nodes) or to the nodes near it, from SeedSequence states
keyed by the link's endpoints. In numpy that is some forty whole-array
operations per draw; on the saturated 1,000-robot table a quarter of the
first seconds went there, every sender drawing 1,000 links. This loop does
the same 32-bit integer arithmetic link by link (in 64-bit words, masked to
32 bits after each product, so it wraps as numpy's uint32 does): the states
are numpy's, bit for bit (tested), and so the normals made from them, which
stay numpy's ``log`` and ``cos``. Compiled on first use and cached, as the
other kernels are.
"""

from __future__ import annotations

import numpy as np

enabled = True
"""Whether ``KeyedStates.states`` uses the compiled loop; benchmarks turn it off."""

_MASK = np.uint64(0xFFFFFFFF)
_MULT_A, _INIT_B, _MULT_B = np.uint64(0x931E8875), np.uint64(0x8B51F9DD), np.uint64(0x58F38DED)
_MIX_L, _MIX_R, _SHIFT = np.uint64(0xCA01F9DD), np.uint64(0x4973F715), np.uint64(16)

_compiled = False


def _states(pool: np.ndarray, consts: np.ndarray, a: np.ndarray, b: np.ndarray, first: np.ndarray,
            second: np.ndarray) -> None:
    """``pool``: the four pool words with the seed and the tag mixed in; ``consts``: the eight hash constants
    of the two key words, in order; each (a[i], b[i])'s two state words into ``first`` and ``second``."""
    mixed_pool = np.empty(4, np.uint64)
    for i in range(a.shape[0]):
        for dst in range(4):
            mixed_pool[dst] = pool[dst]
        for w in range(2):
            word = np.uint64(a[i] if w == 0 else b[i]) & _MASK
            for dst in range(4):
                h = consts[4 * w + dst]
                value = ((word ^ h) * ((h * _MULT_A) & _MASK)) & _MASK
                value ^= value >> _SHIFT
                mixed = (_MIX_L * mixed_pool[dst] - _MIX_R * value) & _MASK
                mixed_pool[dst] = mixed ^ (mixed >> _SHIFT)
        h = _INIT_B
        value = mixed_pool[0] ^ h
        h = (h * _MULT_B) & _MASK
        value = (value * h) & _MASK
        first[i] = value ^ (value >> _SHIFT)
        value = mixed_pool[1] ^ h
        h = (h * _MULT_B) & _MASK
        value = (value * h) & _MASK
        second[i] = value ^ (value >> _SHIFT)


def _compile() -> None:
    global _states, _compiled
    from numba import njit

    _states = njit(cache=True)(_states)
    _compiled = True


def states(pool: list[int], consts: list[int], a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two uint32 state words of every key (as ``KeyedStates.states``, whose pool and constants these are)."""
    if not _compiled:
        _compile()
    first, second = np.empty(len(a), np.uint32), np.empty(len(a), np.uint32)
    _states(np.array(pool, np.uint64), np.array(consts, np.uint64), np.asarray(a, np.int64), np.asarray(b, np.int64),
            first, second)
    return first, second


def warm() -> None:
    """Compile, or load from the cache, now rather than at the first frame."""
    states([1, 2, 3, 4], list(range(8)), np.arange(3), np.arange(3))
