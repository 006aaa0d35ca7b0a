"""The tests' continuous-time reference: ``scipy.signal.lsim`` of several systems at once."""

import numpy as np
from scipy import linalg, signal


def lsim_columns(systems, u, t):
    """``signal.lsim`` of each continuous system (the arguments of ``signal.lti``: a
    ``(num, den)`` or ``(z, p, k)`` tuple) on its column of ``u`` (n, len(systems)): one lsim
    call of the systems side by side (block-diagonal state space of the realisation lsim makes
    of each), so lsim's Python loop over the samples runs once. Returns (n, len(systems))."""
    ss = [signal.lti(*s).to_ss() for s in systems]
    A, B, C, D = (linalg.block_diag(*(getattr(s, m) for s in ss)) for m in "ABCD")
    _, y, _ = signal.lsim((A, B, C, D), np.asarray(u, float).reshape(len(t), len(ss)), t)
    return np.asarray(y).reshape(len(t), len(ss))
