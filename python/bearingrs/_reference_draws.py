"""The communication's counter-based random draws (docs/communication.md, "Random draws") in
NumPy uint64 arithmetic: every number a pure function of (seed, purpose, i, j, k, index)."""

from __future__ import annotations

import numpy as np

#: The purposes of a draw: a lost transmission, position noise, velocity noise, an offset.
LOSS, POSITION, VELOCITY, OFFSET = 1, 2, 3, 4

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MUL1 = np.uint64(0xBF58476D1CE4E5B9)
_MUL2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = (np.uint64(s) for s in (30, 27, 31, 11))


def _key(name, x):
    """``x`` as a uint64 array, refusing what is not a whole number in [0, 2^64)."""
    a = np.asarray(x)
    if a.dtype == np.uint64:
        return a
    if a.dtype.kind not in "iub":
        raise ValueError(f"{name}: expected whole numbers in [0, 2^64), got dtype {a.dtype}")
    if a.dtype.kind == "i" and np.any(a < 0):
        raise ValueError(f"{name}: expected whole numbers in [0, 2^64), got a negative one")
    return a.astype(np.uint64)


def _mix(z):
    """SplitMix64's finaliser on a uint64 array (every operation wraps modulo 2^64)."""
    z = z + _GOLDEN
    z = (z ^ (z >> _S30)) * _MUL1
    z = (z ^ (z >> _S27)) * _MUL2
    return z ^ (z >> _S31)


def counter_uniform(seed, purpose, i, j, k, index):
    """The uniform draw in ``[0, 1)`` of key (seed, purpose, i, j, k, index): ``h =
    mix(seed)``, then ``h = mix(h ^ x)`` for x in (purpose, i, j, k, index), and ``(h >> 11)
    2^-53``. Arguments broadcast against each other; the result is a float array of their
    broadcast shape (a 0-d array for scalars)."""
    seed = int(seed)  # a Python int, so that seeds up to 2^64 - 1 keep every bit
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed: expected a whole number in [0, 2^64), got {seed}")
    parts = np.broadcast_arrays(
        *(
            _key(n, x)
            for n, x in zip(("purpose", "i", "j", "k", "index"), (purpose, i, j, k, index))
        )
    )
    shape = parts[0].shape
    # 1-d arrays throughout: NumPy wraps array arithmetic silently but warns on scalars
    parts = [np.ascontiguousarray(p, dtype=np.uint64).reshape(-1) for p in parts]
    h = _mix(np.full(parts[0].shape, seed, dtype=np.uint64))
    for x in parts:
        h = _mix(h ^ x)
    return ((h >> _S11).astype(np.float64) * 2.0**-53).reshape(shape)


def standard_draw(seed, purpose, i, j, k, c, noise="gaussian"):
    """The zero-mean, unit-variance draw ``z`` of coordinate ``c``: Gaussian,
    ``sqrt(-2 ln(1 - u(.., 2c))) cos(2 pi u(.., 2c + 1))``, or uniform, ``sqrt(3) (2 u(..,
    2c) - 1)``. Arguments broadcast as in :func:`counter_uniform`."""
    c = _key("c", c)
    if noise == "gaussian":
        u1 = counter_uniform(seed, purpose, i, j, k, 2 * c)
        u2 = counter_uniform(seed, purpose, i, j, k, 2 * c + np.uint64(1))
        return np.sqrt(-2.0 * np.log(1.0 - u1)) * np.cos(2.0 * np.pi * u2)
    if noise == "uniform":
        return np.sqrt(3.0) * (2.0 * counter_uniform(seed, purpose, i, j, k, 2 * c) - 1.0)
    raise ValueError(f'noise: expected "gaussian" or "uniform", got {noise!r}')


def random_offsets(seed, n, period_steps):
    """The offsets ``"random"`` gives agents ``0..n-1``, in steps: ``o_i = min(floor(u(seed,
    OFFSET, i, 0, 0, 0) P), P - 1)`` with ``P = period_steps``."""
    P = int(period_steps)
    if P < 1:
        raise ValueError(f"period_steps: expected at least 1, got {period_steps}")
    u = counter_uniform(seed, OFFSET, np.arange(int(n)), 0, 0, 0)
    return np.minimum(np.floor(u * P).astype(np.int64), P - 1)
