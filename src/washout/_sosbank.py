"""A bank of second-order-section filters, each on its own signal, in one compiled call.

``scipy.signal.sosfilt`` filters many signals with ONE set of sections; the washout's channels
each have their own. Calling it once per channel costs tens of microseconds of overhead per call,
more than the filtering itself on the trajectories an optimizer evaluates (6000 samples).
:func:`run` filters C signals through C different cascades in one numba call, with the
arithmetic of ``sosfilt`` (direct form II transposed, ``scipy/signal/_sosfilt.pyx``)::

    y = b0 x + z0;  z0 = b1 x - a1 y + z1;  z1 = b2 x - a2 y

so it agrees with one ``sosfilt`` call per channel to rounding (tested). numba is imported at
the first call; the compiled code is cached on disk (``cache=True``).
"""

from __future__ import annotations

import numpy as np


def _bank_columns(X, coef, idx, z, Y):
    """Filter the columns of X (n, C) into Y (n, C): column ``c`` through the sections
    ``idx[c]:idx[c + 1]`` of ``coef`` in scipy's ``sosfilt`` arithmetic (transposed direct
    form II), states ``z`` updated in place.

    Sample by sample, every column in turn: the columns' recursions are independent, so the
    processor overlaps them (a column at a time waits on each section's own recursion; the
    same operations, 1.6x slower on the perception bank)."""
    n, C = X.shape
    for k in range(n):
        for c in range(C):
            x = X[k, c]
            for s in range(idx[c], idx[c + 1]):
                y = coef[s, 0] * x + z[s, 0]
                z[s, 0] = coef[s, 1] * x - coef[s, 3] * y + z[s, 1]
                z[s, 1] = coef[s, 2] * x - coef[s, 4] * y
                x = y
            Y[k, c] = x


_KERNEL_COLUMNS = None


def jitted_columns():
    """The compiled :func:`_bank_columns` (compiled, or loaded from numba's cache, on first
    use)."""
    global _KERNEL_COLUMNS
    if _KERNEL_COLUMNS is None:
        from numba import njit

        _KERNEL_COLUMNS = njit(cache=True)(_bank_columns)
    return _KERNEL_COLUMNS


def run_columns(X: np.ndarray, coef: np.ndarray, idx: np.ndarray, z: np.ndarray) -> np.ndarray:
    """:func:`run` for signals in the columns of ``X`` (n, C); returns (n, C)."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    Y = np.empty_like(X)
    jitted_columns()(X, coef, idx, z, Y)
    return Y


def available() -> bool:
    """Whether numba can be imported (the bank then runs compiled)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def coefficients(sos_list) -> tuple[np.ndarray, np.ndarray]:
    """``(coef (S, 5) [b0 b1 b2 a1 a2], idx (C + 1,))`` of C filters' sections (S in all)."""
    coef = np.ascontiguousarray(np.concatenate([np.asarray(s)[:, [0, 1, 2, 4, 5]]
                                                for s in sos_list]), dtype=np.float64)
    idx = np.concatenate([[0], np.cumsum([len(s) for s in sos_list])]).astype(np.int64)
    return coef, idx


def run(X: np.ndarray, coef: np.ndarray, idx: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Filter rows ``X`` (C, n) through the cascades ``coef``/``idx``; ``z`` (S, 2), the
    sections' states, is updated in place (so consecutive chunks continue). Returns (C, n)
    (:func:`run_columns` of the transpose)."""
    return run_columns(np.asarray(X).T, coef, idx, z).T
