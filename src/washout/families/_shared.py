"""Pieces the adaptive, optimal and nonlinear families share: the scaled input (batch and one
sample at a time, exactly as :mod:`washout.cueing` scales it) and what the occupant feels."""

from __future__ import annotations

from collections import Counter
from functools import cache

import numpy as np

from washout import cueing
from washout.perception import felt_in_simulator
from washout.pipeline import _felt_step


def scaled_inputs(params, trajectory, vehicle_rates=None):
    """``(fs (N, 3), ws (N, 3))``: the scaled dynamic specific force and Euler-angle rates, as
    :func:`washout.cueing.run` forms them (gain, fuzzy gain, clip)."""
    if vehicle_rates is None:
        vehicle_rates = cueing.vehicle_euler_rates(trajectory.angular_velocity, trajectory.dt,
                                                   trajectory.initial_attitude)
    return (cueing.scale_forces(trajectory.specific_force, params),
            cueing.scale_rates(vehicle_rates, params))


#: Streaming twin of :func:`scaled_inputs` (pure floats, as ``WashoutStream.step``, soft limit
#: included): the one in :mod:`washout.cueing`.
InputScaler = cueing._ScaledInput


#: What the occupant feels for one sample: the pipeline's streaming ``felt`` stage (the formulas
#: of :func:`washout.pipeline.felt`, over floats).
felt_step = _felt_step


def result(t, pos, euler, acc, erates, tilt) -> cueing.CueingResult:
    """A :class:`~washout.cueing.CueingResult` with the felt motion of
    :func:`washout.perception.felt_in_simulator`."""
    f_felt, w_felt = felt_in_simulator(acc, euler, erates)
    return cueing.CueingResult(t=t, pose=np.concatenate([pos, euler], axis=1),
                               acceleration=acc, euler_rates=erates, tilt=tilt,
                               felt_specific_force=f_felt, felt_angular_velocity=w_felt)


def filt(f, x):
    """Run a DiscreteFilter from the steady state of the first sample."""
    y, _ = f.run(x, zi=f.initial_state(x[0]))
    return y


#: Below this many samples a family's batch runs its pure-Python loop instead of the compiled
#: kernel: numba's first compile of a kernel takes seconds (later processes load it from
#: numba's on-disk cache), so a short log is done sooner without it.
COMPILE_MIN_SAMPLES = 3000


#: After this many shorter batch runs of one bit-identical kernel in a process, the kernel
#: runs them too: tuning runs the same trajectory hundreds of times, so its compile (or load
#: from numba's cache) is paid once, while a single short ``simulate`` never loads numba.
WARM_RUNS = 2
_runs: Counter = Counter()


def use_kernel(n: int, compiled: bool | None, warm: str | None = None) -> bool:
    """Whether a batch of ``n`` samples runs the compiled kernel: ``compiled`` if given, else
    from :data:`COMPILE_MIN_SAMPLES` samples on, or, for a kernel named by ``warm``, after
    :data:`WARM_RUNS` runs in this process. Only kernels bit-identical to their pure twin
    (tested) pass ``warm``, so the results never depend on which ran."""
    if compiled is not None:
        return bool(compiled)
    if n >= COMPILE_MIN_SAMPLES:
        return True
    if warm is None:
        return False
    _runs[warm] += 1
    return _runs[warm] > WARM_RUNS


@cache
def jitted(fn):
    """``fn`` compiled by ``numba.njit(cache=True)``, or None without numba (an optional
    accelerator, like :mod:`washout.kernels`, whose filter-section kernels the families' loops
    call and which are compiled here first, so the cache is dropped when ``kernels.py``
    changes: :func:`washout.kernels.njit_cached`); one dispatcher per function and process."""
    try:
        import numba  # noqa: F401  (availability)
    except ImportError:  # pragma: no cover - numba is in the test extra
        return None
    from washout import kernels

    kernels._compiled()
    return kernels.njit_cached(fn, (kernels,))


def sos_table(filters) -> tuple[np.ndarray, np.ndarray]:
    """``(coef (S, 7), idx (len + 1,))`` of DiscreteFilters for :func:`washout.kernels._sos_step`:
    rows ``b0 b1 b2 a1 a2`` and the unit steady state of every section, filter ``i`` spanning
    rows ``idx[i]:idx[i + 1]`` (the layout of the classical kernels)."""
    rows = [np.concatenate([f.sos[:, [0, 1, 2, 4, 5]], f.initial_state(1.0)], axis=1)
            for f in filters]
    coef = np.ascontiguousarray(np.concatenate(rows), dtype=np.float64)
    idx = np.concatenate([[0], np.cumsum([r.shape[0] for r in rows])]).astype(np.float64)
    return coef, idx
