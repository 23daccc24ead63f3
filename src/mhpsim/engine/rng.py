"""Counter-based random numbers: every draw is a pure function of its coordinates.

A trial's randomness (initial orientation, sensor noise, actuation noise) is a
function of ``(base seed, trial index, step, stream, element)`` only (docs/model.md §8), so a
result never depends on batch size, chunking, worker count or the order in which
trials run.  The generator is SplitMix64 (Steele, Lea & Flood 2014): the key for one
(seed, trial, step, stream) is a chain of SplitMix64 finalisers; the elements are the
SplitMix64 sequence started at that key.  Uniforms take the top 53 bits.
"""
from __future__ import annotations

import numpy as np

from mhpsim.errors import MhpsimError

#: the SplitMix64 increment: element e of a stream is the finaliser of key + (e + 1) GOLDEN
GOLDEN = _GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)

#: Stream ids: one per kind of randomness.  SENSOR_GROUPED is the engine's
#: sensor noise (one draw per outer module, see :mod:`mhpsim.engine.kernels`); GOAL
#: the goal's random motion (docs/model.md "Moving goals").
INIT, SENSOR, CONTACT, ACTUATION, SENSOR_GROUPED, GOAL = 1, 2, 3, 4, 5, 6
#: the held noise model's once-per-trial draws (step 0): the engine's grouped sensors, the
#: oracle's per-sensor goal and contact sensors, the pumps of both
HELD_SENSOR_GROUPED, HELD_SENSOR, HELD_CONTACT, HELD_ACTUATION = 7, 8, 9, 10


def _mix(z: np.ndarray) -> np.ndarray:
    """SplitMix64 output function applied to z + golden (wrapping uint64 arithmetic).

    Written with in-place operations (one temporary) because the noise paths call it
    for every sensor of every module at every step.
    """
    z = z + _GOLDEN
    t = z >> _S30
    z ^= t
    z *= _M1
    np.right_shift(z, _S27, out=t)
    z ^= t
    z *= _M2
    np.right_shift(z, _S31, out=t)
    z ^= t
    return z


def check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**64:
        raise MhpsimError(f"seed must be an integer in [0, 2^64), got {seed!r}")
    return int(seed)


def keys(seed: int, trials: np.ndarray, step: int, stream: int) -> np.ndarray:
    """(B,) uint64 key of each trial's stream at one step."""
    with np.errstate(over="ignore"):
        k = _mix(np.full(len(trials), np.uint64(seed), dtype=np.uint64))
        k = _mix(k ^ np.asarray(trials, dtype=np.uint64))
        k = _mix(k ^ np.uint64(step))
        return _mix(k ^ np.uint64(stream))


def uniforms(seed: int, trials: np.ndarray, step: int, stream: int, n: int) -> np.ndarray:
    """(B, n) float64 in [0, 1): element ``e`` of trial ``trials[b]``'s stream at ``step``."""
    k = keys(seed, trials, step, stream)
    with np.errstate(over="ignore"):
        x = k[:, None] + _weyl(n)[None, :]
        bits = _mix(x)
        bits >>= _S11
    out = bits.astype(np.float64)
    out *= 1.0 / 9007199254740992.0
    return out


def element(seed: int, trials: np.ndarray, step: int, stream: int, e: int) -> np.ndarray:
    """(B,) float64 in [0, 1): element ``e`` alone of each trial's stream at ``step``."""
    k = keys(seed, trials, step, stream)
    with np.errstate(over="ignore"):
        bits = _mix(k + np.uint64(e) * _GOLDEN) >> _S11
    return bits.astype(np.float64) * (1.0 / 9007199254740992.0)


_WEYL: dict = {}


def _weyl(n: int) -> np.ndarray:
    """(n,) uint64: e * golden for e = 0..n-1 (cached: the noise paths reuse n)."""
    w = _WEYL.get(n)
    if w is None:
        with np.errstate(over="ignore"):
            w = np.arange(n, dtype=np.uint64) * _GOLDEN
        w.setflags(write=False)
        if len(_WEYL) < 64:
            _WEYL[n] = w
    return w


def flip(bits: np.ndarray, p: float, u: np.ndarray) -> np.ndarray:
    """The flip noise model: with probability p (u < p) a bit is negated."""
    return np.where(u < p, ~bits, bits)


def corrupt(bits: np.ndarray, p: float, u: np.ndarray) -> np.ndarray:
    """The replace noise model (docs/model.md §3, §5): with probability p a bit is replaced by a uniformly random bit.

    One uniform per bit: u < p/2 gives 0, p/2 <= u < p gives 1, otherwise the true bit.
    """
    out = np.where(u < p, u >= 0.5 * p, bits)
    return out
