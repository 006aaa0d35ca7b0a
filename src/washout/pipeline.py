"""The washout pipeline: the one place that says what happens to a sample, and in which order.

Every command goes through :data:`STAGES`, in this order (``simulate``, the fitness of
``optimize``, ``tune_pareto``, ``report`` and the real-time loop)::

    cueing       vehicle specific force and body rates -> platform motion of the occupant's head
                 (pose, inertial acceleration, Euler rates; :mod:`washout.cueing`)
    head_pose    that pose is the head's: what the occupant's motion is judged on
    joint_pose   -> the platform's joint-plane pose (``StewartPlatform.head_offset``)
    limiter      -> the limited joint-plane pose (pulled back toward neutral where out of reach)
    envelope     -> what the actuators can follow of it: per-DOF and per-actuator speed and
                 acceleration limits (:class:`washout.envelope.MotionEnvelope`); its legs are
                 the command (``envelope=False``: skipped, the limiter's pose and its legs)
    kinematics   -> leg lengths, their velocities and accelerations, the utilisation of the
                 commanded and of the limited (limited and enveloped) motion
    felt         -> the specific force and angular velocity felt at the head (commanded motion
                 from the cueing's own acceleration and rates; limited motion by differences
                 where the limiter or the envelope acted)
    perception   -> what the vestibular models perceive of it (and of the vehicle: the reference)
    metrics      -> per-DOF metrics of the perceived limited motion against the reference
    fitness      -> the paper's fitness terms and constraints of the commanded motion

:class:`Run` is the batch form, over consecutive chunks of a trajectory with every state carried
(filters, rate limiter, attitude integration, differences, running sums), so a chunked run
equals one run and memory is bounded at any length. :class:`Stream` is its streaming twin, one
sample per call, over the same stages (tested equal to 1e-12). Velocities and accelerations have
one definition, :func:`washout.platform.kinematics.time_derivatives` (backward differences).

The sequential stages run compiled (:mod:`washout.kernels`, numba) when it is available and the
parameter set is the classical washout (``params.family`` None); otherwise, and with
``compiled=False``, the pure functions of :mod:`washout.cueing` and :mod:`washout.platform` run,
which are the reference the compiled ones are tested against.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np

from washout import _judgekernel, cueing
from washout.conventions import F_REST, G
from washout.errors import ParameterError
from washout.metrics import MetricsAccumulator, Moments, Trapezoid
from washout.perception import THRESHOLDS, VestibularModel
from washout.platform import (
    PoseLimiter,
    StewartPlatform,
    UtilisationAccumulator,
    head_pose,
    joint_pose,
    leg_lengths,
    limit_pose,
)
from washout.platform.kinematics import time_derivatives
from washout.platform.limits import kernel_constraint_values
from washout.trajectory import Trajectory

#: The stage order (see the module docstring); :meth:`Run.feed` and :meth:`Stream.step` follow it.
STAGES = ("cueing", "head_pose", "joint_pose", "limiter", "envelope", "kinematics", "felt",
          "perception", "metrics", "fitness")

#: Samples per chunk of a long run: large enough that per-call overhead vanishes, small enough
#: that every temporary stays in cache (measured, white noise at 1 kHz: 0.63-0.73 us per sample
#: at 16 384 against 0.82-1.04 at 65 536).
CHUNK = 16_384

#: A single :func:`simulate` shorter than this runs the pure path unless numba is already
#: loaded (``compiled=None``): importing numba and loading the cached kernels costs more
#: than they save on a short run (measured: ``washout simulate --scenario step`` 4.1-4.5 s
#: pure against 5.8-7.5 s compiled on the loaded project machine).
AUTO_COMPILED_MIN = 100_000

#: Likewise for the envelope stage, whose interpreted kernel is slower (about 70 us a sample
#: against 1 us compiled, measured on the loaded project machine): below this many samples,
#: and unless numba is already loaded, it runs interpreted (importing numba and loading the
#: cached kernels costs about 0.4-0.6 s: ``washout simulate --scenario step`` 1.6-1.8 s with
#: them against 1.2 s without).
AUTO_COMPILED_ENVELOPE_MIN = 5_000

#: Bytes of the one block :func:`_keep_freed_memory` allocates and frees (untouched): just
#: under glibc's 32 MiB ceiling of its dynamic mmap threshold (DEFAULT_MMAP_THRESHOLD_MAX).
_HEAP_PRIMER = 32 * 2**20 - 2**16
_heap_primed = False


def _keep_freed_memory() -> None:
    """Let the heap keep the memory a chunk frees, so that the next chunk (or run) does not
    fault it in afresh.

    A chunk's arrays take about 11 MB (16 384 samples); when they are freed at the top of
    the heap, glibc returns whatever exceeds its trim threshold to the system, and the next
    chunk faults the same pages in again (zeroed): measured 2 600 faults, 8-10 ms, per 60 s
    run at 1 kHz, after each chunk or at each run's end depending on what the process did
    before (after ``bench_pipeline.bench_step``: 58 000 faults and 1.1 us a sample instead of
    0.63). glibc raises the threshold by itself (to twice the block) the first time the
    process frees an mmapped block larger than its current mmap threshold, which is why runs
    of 10 min or more, whose trajectory arrays are such blocks, never paid it. This does that
    once, with one untouched block just under the heuristic's 32 MiB ceiling: no page is
    faulted, the heuristic stays on (unlike ``mallopt``), and other allocators only see one
    large allocation come and go."""
    global _heap_primed
    if not _heap_primed:
        _heap_primed = True
        np.empty(_HEAP_PRIMER, dtype=np.uint8)  # made and freed at once: one mmap, one munmap


_THRESHOLDS = np.array([THRESHOLDS[d] for d in ("fx", "fy", "fz", "wx", "wy", "wz")])


def _kernels(compiled, params=None):
    k = cueing._kernels(compiled)
    if k is None or params is None:
        return k
    return k if params.family is None else None


def _envelope(platform, dt, compiled=None):
    """The envelope stage's state: compiled unless ``compiled`` is False (the interpreted
    kernel is the same function; tested equal)."""
    from washout.envelope import MotionEnvelope

    return MotionEnvelope(platform, dt, jit=None if compiled is None else bool(compiled))


# -- the reference side: what the vehicle's occupant perceives (parameter independent) ---------

def dead_zone(x: np.ndarray, width: np.ndarray) -> np.ndarray:
    """sign(x) * max(|x| - width, 0): what is left of a signal above its threshold (written
    as ``x - clip(x, -width, width)``, the same numbers in fewer passes)."""
    return x - np.minimum(np.maximum(x, -width), width)


@dataclass(eq=False)
class Reference:
    """What a trajectory contributes independently of the parameters (computed once for a
    fitness problem; chunk by chunk, by :class:`VehicleSide`, for a long simulation)."""

    trajectory: Trajectory
    model: VestibularModel
    vehicle_rates: np.ndarray      # (N, 3) Euler-angle rates of the vehicle
    reference: np.ndarray          # (N, 6) perceived in the vehicle
    felt_reference: np.ndarray     # (N, 6) its deviation from rest through the dead zone
    rest: np.ndarray               # (6,) perceived signals at rest
    thresholds: np.ndarray         # (6,) dead-zone widths (zeros: none)
    excited: np.ndarray            # (6,) bool


def rest_perception(model: VestibularModel) -> np.ndarray:
    """The perceived signals (6,) of a cab at rest."""
    s = model.perceive(np.tile(F_REST, (2, 1)), np.zeros((2, 3)))
    return np.hstack([s.specific_force[0], s.angular_velocity[0]])


_MODELS: dict = {}


def _model(dt: float) -> tuple[VestibularModel, np.ndarray]:
    """The default vestibular model at ``dt`` and its perception at rest (a copy for each
    caller; writable, as the compiled kernels' signatures expect), made once per sample time
    (their design is about half of a :func:`simulate`'s fixed cost, 1.5 of 3 ms; the model
    holds no run state: each run's filter banks copy its template)."""
    key = float(dt)
    hit = _MODELS.get(key)
    if hit is None:
        model = VestibularModel(key)
        if len(_MODELS) >= 8:
            _MODELS.pop(next(iter(_MODELS)))
        hit = _MODELS[key] = (model, rest_perception(model))
    return hit[0], hit[1].copy()


def reference(trajectory: Trajectory, thresholds: bool = True, *,
              compiled: bool | None = None) -> Reference:
    """The :class:`Reference` of a whole trajectory."""
    model = VestibularModel(trajectory.dt)
    side = VehicleSide(model, trajectory.dt, trajectory.initial_attitude, compiled=compiled)
    rates, r = side.run(trajectory.specific_force, trajectory.angular_velocity)
    rest = rest_perception(model)
    width = _THRESHOLDS if thresholds else np.zeros(6)
    return Reference(trajectory, model, rates, r, dead_zone(r - rest, width), rest, width,
                     r.std(axis=0) > 1e-6)


class _Perceiver:
    """The vestibular models over consecutive chunks of felt motion, state carried."""

    def __init__(self, model: VestibularModel, compiled: bool | None = None):
        # the model's filters are the same for every candidate: their bank is built once and
        # kept with the model
        banks = model.__dict__.setdefault("_pipeline_banks", {})
        if compiled not in banks:
            banks[compiled] = cueing._Channels(model.filters, compiled=compiled)
        tpl = (model, banks[compiled])
        self._bank = cueing._Channels.like(tpl[1])

    def run(self, f: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Perceived ``fx fy fz wx wy wz`` (n, 6) of specific force and body rates (n, 3)."""
        return self._bank.run_columns(_columns(f, w))

    def run_columns(self, x: np.ndarray) -> np.ndarray:
        """:meth:`run` of ``x`` (n, 6), the columns ``f`` then ``w``."""
        return self._bank.run_columns(x)


def _columns(f: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``[f w]`` (n, 6) of two (n, 3) arrays. Float64 C-contiguous ones are copied row by row
    as 24-byte items (numpy's copy of a 3-column block into a strided one is about 2.5x
    slower: a short inner loop per row); the same numbers."""
    x = np.empty((f.shape[0], 6))
    if (f.dtype == w.dtype == np.float64 and f.ndim == w.ndim == 2 and f.shape[1] == 3
            and f.shape == w.shape and f.flags.c_contiguous and w.flags.c_contiguous):
        xv = x.view("V24")
        xv[:, 0], xv[:, 1] = f.view("V24")[:, 0], w.view("V24")[:, 0]
    else:
        x[:, :3], x[:, 3:] = f, w
    return x


class VehicleSide:
    """The vehicle's Euler rates (attitude integrated from its body rates) and its perception,
    over consecutive chunks of a trajectory."""

    def __init__(self, model: VestibularModel, dt: float, initial_attitude=(0.0, 0.0, 0.0), *,
                 compiled: bool | None = None):
        self.dt = float(dt)
        self._att = np.array(initial_attitude, dtype=float)
        self._k = _kernels(compiled)
        self._perceive = _Perceiver(model, compiled)

    def euler_rates(self, w: np.ndarray) -> np.ndarray:
        if self._k is None:
            rates = cueing.vehicle_euler_rates(w, self.dt, self._att)
        else:
            rates = self._k.vehicle_euler_rates(w, self.dt, self._att)
        # the attitude after the chunk: the same sequential sums as the integrator's
        # (a copy: a view would keep the chunk's (n + 1, 3) sums alive until the next chunk)
        self._att = np.cumsum(np.vstack([self._att, self.dt * rates]), axis=0)[-1].copy()
        return rates

    def run(self, f, w) -> tuple[np.ndarray, np.ndarray]:
        """Vehicle Euler rates (n, 3) and perceived signals (n, 6) of one chunk."""
        return self.euler_rates(w), self._perceive.run(f, w)


# -- stages shared by the batch and streaming forms --------------------------------------------

def felt(acceleration, euler, euler_rates) -> tuple[np.ndarray, np.ndarray]:
    """Stage ``felt``: specific force and body angular velocity felt at the head (n, 3) each.

    ``f = R(euler)^T (a - g)``, g = (0, 0, +G) inertial, and the body rates of the Euler angles
    and their rates (Z-Y-X): the formulas of :func:`washout.perception.felt_in_simulator`,
    written over columns so that no (n, 3, 3) array is formed.
    """
    a = np.asarray(acceleration, dtype=float)
    e = np.asarray(euler, dtype=float)
    de = np.asarray(euler_rates, dtype=float)
    cr, sr = np.cos(e[:, 0]), np.sin(e[:, 0])
    cp, sp = np.cos(e[:, 1]), np.sin(e[:, 1])
    cy, sy = np.cos(e[:, 2]), np.sin(e[:, 2])
    ux, uy, uz = a[:, 0], a[:, 1], a[:, 2] - G
    x1 = cy * ux + sy * uy          # R^T = Rx^T Ry^T Rz^T
    y1 = cy * uy - sy * ux
    x2 = cp * x1 - sp * uz
    z2 = sp * x1 + cp * uz
    f = np.column_stack([x2, cr * y1 + sr * z2, cr * z2 - sr * y1])
    dr, dp, dy = de[:, 0], de[:, 1], de[:, 2]
    w = np.column_stack([dr - dy * sp, dp * cr + dy * sr * cp, dy * cr * cp - dp * sr])
    return f, w


def _felt_step(acc, euler, rates):
    """:func:`felt` for one sample over floats (the streaming twin), in the operation order of
    the compiled step (:mod:`washout.kernels`), so the two agree exactly."""
    R = cueing._matrix(euler)
    u = (acc[0], acc[1], acc[2] - G)
    ff = tuple(R[0][j] * u[0] + R[1][j] * u[1] + R[2][j] * u[2] for j in range(3))
    sr, cr = math.sin(euler[0]), math.cos(euler[0])
    sp, cp = math.sin(euler[1]), math.cos(euler[1])
    dr, dp, dy = rates
    return ff, (dr - dy * sp, dp * cr + dy * sr * cp, -dp * sr + dy * cr * cp)


class _LimitedMotion:
    """Stage ``felt`` of the limited motion: where the limiter acted on a sample or on either
    of the two before it (the difference stencil), the head's limited pose is differenced
    (:func:`time_derivatives`: acceleration of the position, Euler rates of the angles);
    elsewhere the limited motion is the commanded one and its own acceleration and rates
    are used."""

    def __init__(self, dt: float):
        self.dt = dt
        self._prev = None
        self._acted = np.zeros(2, dtype=bool)

    def run(self, head, acted, acceleration, euler, euler_rates):
        """The limited motion's acceleration, Euler angles and rates (n, 3) each."""
        idx, a, e, v = self.run_rows(head, acted)
        if idx.size == 0:
            return acceleration, euler, euler_rates
        acc, eul, rates = acceleration.copy(), euler.copy(), euler_rates.copy()
        acc[idx], eul[idx], rates[idx] = a, e, v
        return acc, eul, rates

    def run_rows(self, head, acted):
        """The rows ``idx`` of the chunk where the limited motion differs from the commanded
        one, and its acceleration, Euler angles and rates there, (len(idx), 3) each (what
        :meth:`run` puts into those rows; the other rows are the commanded motion's)."""
        prev = self._prev
        # (a copy: a view would keep the chunk's poses alive until the next chunk)
        self._prev = (head if prev is None or head.shape[0] >= 2
                      else np.concatenate([prev, head]))[-2:].copy()
        flags = np.concatenate([self._acted, acted])
        need = flags[2:] | flags[1:-1] | flags[:-2]
        self._acted = flags[-2:]
        idx = np.flatnonzero(need)
        if idx.size == 0:
            z = np.empty((0, 3))
            return idx, z, z, z
        # time_derivatives on the rows that need them (with their two samples before)
        hist = head if prev is None else np.concatenate([prev, head])
        m = 0 if prev is None else prev.shape[0]
        rows = idx + m
        if rows[0] >= 2:
            # each row's three-sample window, differenced as one batch (the same operations
            # element by element as over the whole history, without differencing the rows
            # between them)
            v, a = time_derivatives(hist[rows[:, None] + np.arange(-2, 1)], self.dt)
            v, a = v[:, 2], a[:, 2]
            rows = np.arange(idx.size)
        else:
            # from the start of the history, where time_derivatives pads with zeros as the
            # one definition says
            v, a = time_derivatives(hist, self.dt)
        return idx, a[rows, :3], head[idx, 3:], v[rows, 3:]


class _FitnessTerms:
    """Stage ``fitness``: the paper's terms (eqs. 6-10, :mod:`washout.fitness`) over
    consecutive chunks, from running sums."""

    def __init__(self, dt, rest, width):
        self.dt = dt
        self.rest, self.width = rest, width
        self._ise, self._ise_der, self._dis = Trapezoid(), Trapezoid(), Trapezoid()
        self._mom = Moments()
        self._prev_err = None
        self.n = 0

    def update(self, ref, ref_felt, sim, pose):
        err = ref_felt - dead_zone(sim - self.rest, self.width)
        self._ise.update(err * err)
        if self._prev_err is None:
            der = np.diff(err, axis=0) / self.dt
        else:
            der = np.diff(np.vstack([self._prev_err, err]), axis=0) / self.dt
        self._prev_err = err[-1:]
        self._ise_der.update(der * der)
        self._mom.update(ref, sim)
        self._dis.update(pose * pose)
        self.n += err.shape[0]

    def terms(self, w) -> np.ndarray:
        """``err err_der cor dis`` (4,) with the weights ``w`` (FitnessWeights)."""
        dt = self.dt
        T = (self.n - 1) * dt
        ise, ise_der, sq = self._ise.value(dt), self._ise_der.value(dt), self._dis.value(dt)
        j_err = (w.k_err_f * ise[:3].sum() + w.k_err_w * ise[3:].sum()) / T
        j_der = (w.k_der_f * ise_der[:3].sum() + w.k_der_w * ise_der[3:].sum()) / T
        corr = self._mom.correlation()
        excited = self._mom.std_a() > 1e-6
        j_cor = 0.0
        for group, k_cor in ((slice(0, 3), w.k_cor_f), (slice(3, 6), w.k_cor_w)):
            ex = excited[group]
            if ex.any():
                j_cor += k_cor * (1.0 - corr[group][ex].mean()) ** 2
        j_dis = (w.k_S * sq[:3].sum() + w.k_beta * sq[3:].sum()) / T
        return np.array([j_err, j_der, j_cor, j_dis])


# -- batch ---------------------------------------------------------------------------------------

@dataclass(eq=False)
class Frame:
    """What the stages made of one chunk (arrays (n, ...); None where a stage did not run)."""

    cues: cueing.CueingResult
    joint: np.ndarray | None = None          # commanded joint-plane pose
    limited: np.ndarray | None = None        # limited joint-plane pose
    acted: np.ndarray | None = None          # (n,) bool: the limiter acted
    scale: np.ndarray | None = None          # (n,) the limiter's factor (1: untouched)
    enveloped: np.ndarray | None = None      # (n,) bool: the envelope acted (None: no envelope)
    legs: np.ndarray | None = None           # the command: the envelope's (or limited pose's)
    perceived_commanded: np.ndarray | None = None
    perceived: np.ndarray | None = None      # of the limited motion (commanded without one)


@dataclass
class Outcome:
    """What a run judged: fitness terms (4,), platform constraints S.t.4-5 (2,), metrics, the
    utilisation of the commanded and of the limited motion, and the limiter's and the
    envelope's counts (samples on which they acted; ``envelope_acted`` None without one)."""

    terms: np.ndarray
    constraints: np.ndarray
    metrics: object = None
    utilisation_commanded: object = None
    utilisation_limited: object = None
    limiter_acted: int = 0
    frames: list = field(default_factory=list)
    envelope_acted: int | None = None


class Run:
    """One parameter set over consecutive chunks of one trajectory: the batch pipeline.

    Parameters
    ----------
    params : WashoutParams
    dt : float
    platform : StewartPlatform, optional
        Without one the stages joint_pose to kinematics are skipped and S.t.4-5 are -inf.
    weights : FitnessWeights
    model, rest, width : the vestibular model, the perceived signals at rest, the dead zone.
    limit : bool
        Run the limiter (and the felt motion, perception and metrics of the limited motion);
        the fitness only judges the commanded motion and does not need it.
    envelope : bool
        With ``limit``, run the envelope stage after the limiter: the limited motion is then
        what the actuators can follow (:class:`washout.envelope.MotionEnvelope`, from rest at
        neutral, its state carried across chunks).
    envelope_compiled : bool or None
        The envelope's kernel compiled (None: when numba is installed) or interpreted (False).
    judge_metrics : bool
        Accumulate :class:`~washout.metrics.Metrics` and the violation counts of utilisation.
    keep : bool
        Keep every chunk's :class:`Frame` (for results that hold the whole series).
    trajectory : Trajectory, optional
        Needed (and fed in one chunk) for a family other than the classical washout.
    """

    def __init__(self, params, dt: float, *, platform: StewartPlatform | None, weights, model,
                 rest, width, limit: bool = True, judge_metrics: bool = True,
                 keep: bool = False, compiled: bool | None = None,
                 trajectory: Trajectory | None = None, envelope: bool = True,
                 envelope_compiled: bool | None = None):
        self.params, self.dt, self.platform, self.weights = params, float(dt), platform, weights
        self._k = _kernels(compiled, params)
        self._family = params.family is not None
        self._trajectory = trajectory
        self._cue = None if self._family else cueing.WashoutBatch(params, dt, compiled=compiled)
        self._limit = limit and platform is not None
        self._keep = keep
        self._frames = []
        self._perceive_cmd = _Perceiver(model, compiled)
        self._terms = _FitnessTerms(self.dt, rest, width)
        self._metrics = MetricsAccumulator(self.dt) if judge_metrics else None
        self._util_cmd = self._util_lim = None
        self._judge_state = None
        self._acted = 0
        self._env = None
        self._env_acted = 0
        if platform is not None:
            self._pa = None if self._k is None else self._k.platform_arrays(platform)
            self._offset = any(platform.head_offset)
            self._util_cmd = UtilisationAccumulator(platform, dt, counts=judge_metrics,
                                                    compiled=compiled)
            if self._limit:
                self._util_lim = UtilisationAccumulator(platform, dt, compiled=compiled)
                self._perceive_lim = _Perceiver(model, compiled)
                self._limited_motion = _LimitedMotion(self.dt)
                if envelope:
                    self._env = _envelope(platform, self.dt, envelope_compiled)
        self._fed = False

    # the platform stages, compiled or pure
    def _joint(self, pose):
        if not self._offset:
            return pose
        if self._pa is not None:
            return self._k.joint_pose(pose, self._pa.head_offset)
        return joint_pose(self.platform, pose)

    def _head(self, pose):
        if not self._offset:
            return pose
        if self._pa is not None:
            return self._k.head_pose(pose, self._pa.head_offset)
        return head_pose(self.platform, pose)

    def _legs(self, pose):
        if self._pa is not None:
            pa = self._pa
            return self._k.leg_lengths(pa.base_joints, pa.platform_joints, pa.neutral_height,
                                       pose)
        return leg_lengths(self.platform, pose)

    def _limiter(self, pose):
        if self._pa is not None:
            pa = self._pa
            return self._k.limit_pose(pa.base_joints, pa.platform_joints, pa.neutral_height,
                                      pa.excursion, pa.lo, pa.hi, pose)
        r = limit_pose(self.platform, pose)
        return r.pose, r.acted, r.scale

    def feed(self, t, specific_force, vehicle_rates, ref, ref_felt) -> Frame:
        """Run every stage over one chunk: time (n,), vehicle specific force (n, 3), vehicle
        Euler rates (n, 3), reference perception (n, 6) and its dead-zoned deviation (n, 6)."""
        # cueing (platform motion only); its pose is the head's (stage head_pose)
        if self._family:
            if self._fed:
                raise ParameterError(f"{self.params.name}: a {self.params.family.section} "
                                     "family runs over the whole trajectory in one chunk")
            cues = self.params.family.run(self.params, self._trajectory,
                                          vehicle_rates=vehicle_rates)
        else:
            cues = self._cue.run(t, specific_force, vehicle_rates)
        self._fed = True
        pose = cues.pose
        frame = Frame(cues)
        head_limited = None
        if self.platform is not None:
            # joint_pose, limiter, kinematics (commanded; limited)
            frame.joint = self._joint(pose)
            if self._limit and self._pa is not None and hasattr(self._k, "platform_stage"):
                pa = self._pa  # the four stages in one compiled pass
                rot = None if self._family else self._cue.rotation(pose.shape[0])
                ps = self._k.platform_stage(pa.base_joints, pa.platform_joints,
                                            pa.neutral_height, pa.excursion, pa.lo, pa.hi,
                                            pa.head_offset, pose, rotation=rot)
                self._util_cmd.update(frame.joint, ps.legs_commanded)
                frame.limited, frame.acted, frame.scale, frame.legs = (ps.joint, ps.acted,
                                                                       ps.scale, ps.legs)
                head_limited = ps.pose
            else:
                self._util_cmd.update(frame.joint, self._legs(frame.joint))
                if self._limit:
                    frame.limited, frame.acted, frame.scale = self._limiter(frame.joint)
                    frame.legs = self._legs(frame.limited)
            if self._limit:
                self._acted += int(np.count_nonzero(frame.acted))
                if self._env is not None:  # envelope: what the actuators follow of it
                    frame.limited, frame.legs, frame.enveloped = \
                        self._env.track_chunk(frame.limited)
                    self._env_acted += int(np.count_nonzero(frame.enveloped))
                    head_limited = None
                self._util_lim.update(frame.limited, frame.legs)
        # felt and perception: the commanded motion, then the limited motion
        euler = pose[:, 3:]
        if self._k is not None and cues.felt_specific_force is not None:
            f, w = cues.felt_specific_force, cues.felt_angular_velocity  # fused in the kernel
        else:
            f, w = felt(cues.acceleration, euler, cues.euler_rates)
        felt_cmd = _columns(f, w)
        frame.perceived_commanded = self._perceive_cmd.run_columns(felt_cmd)
        frame.perceived = frame.perceived_commanded
        if self._limit:
            if head_limited is None:
                head_limited = self._head(frame.limited)
            acted = frame.acted if frame.enveloped is None else frame.acted | frame.enveloped
            rows, *motion = self._limited_motion.run_rows(head_limited, acted)
            if self._acted == 0 and self._env_acted == 0:
                # nothing limited yet: the same motion, the same perception
                self._perceive_lim._bank.copy_state(self._perceive_cmd._bank)
            else:
                felt_lim = felt_cmd
                if rows.size:  # felt differs only where the differences replaced the motion
                    felt_lim = felt_cmd.copy()
                    felt_lim[rows, :3], felt_lim[rows, 3:] = felt(*motion)
                frame.perceived = self._perceive_lim.run_columns(felt_lim)
        # metrics (the limited motion), fitness (the commanded motion)
        if self._k is not None:  # both in one compiled pass, the same running sums
            _judgekernel.update(self, ref, ref_felt, frame.perceived_commanded,
                                frame.perceived, pose)
        else:
            if self._metrics is not None:
                self._metrics.update(ref, frame.perceived, pose)
            self._terms.update(ref, ref_felt, frame.perceived_commanded, pose)
        if self._keep:
            self._frames.append(frame)
        return frame

    def _load_judge_state(self) -> None:
        """Hand the compiled pass's sums to the accumulators, which form the results."""
        _load_judge_state(self._judge_state, self._metrics, self._terms)

    def finish(self) -> Outcome:
        if self._judge_state is not None:
            self._load_judge_state()
        cons = np.full(2, -np.inf)
        if self._util_cmd is not None:
            st4, st5 = self._util_cmd.constraint_values()
            cons = np.array([float(st4), float(st5)])
        return Outcome(
            terms=self._terms.terms(self.weights), constraints=cons,
            metrics=None if self._metrics is None else self._metrics.result(),
            utilisation_commanded=(None if self._util_cmd is None or not self._util_cmd.counts
                                   else self._util_cmd.result()),
            utilisation_limited=None if self._util_lim is None else self._util_lim.result(),
            limiter_acted=self._acted, frames=self._frames,
            envelope_acted=None if self._env is None else self._env_acted)


def _load_judge_state(st: dict, metrics, terms) -> None:
    """Hand the compiled sums ``st`` (:func:`washout._judgekernel.new_state`'s keys) to the
    accumulators ``metrics`` (None: none) and ``terms``, which form the results."""
    n = st["n"]

    def moments(mom, a0, b0, s):
        mom.n, mom._a0, mom._b0 = n, a0, b0
        mom._sa, mom._sb, mom._saa, mom._sbb, mom._sab = (s[i].copy() for i in range(5))

    def trapezoid(tz, first, total, last):
        tz._first, tz._sum, tz._last = first.copy(), total.copy(), last.copy()

    if metrics is not None:
        m = metrics
        moments(m._mom, st["m_a0"], st["m_b0"], st["m_s"])
        trapezoid(m._ise, st["m_first"], st["m_s"][5], st["m_last"])
        m._sq, m._maxe, m._exc = st["m_s"][6].copy(), st["m_max"][0].copy(), \
            st["m_max"][1].copy()
    t = terms
    moments(t._mom, st["f_a0"], st["f_b0"], st["f_s"])
    for tz, row, srow in ((t._ise, 0, 5), (t._ise_der, 1, 6), (t._dis, 2, 7)):
        trapezoid(tz, st["f_first"][row], st["f_s"][srow], st["f_last"][row])
    t.n = n


def _fused(ref: Reference, platform, k):
    """The :class:`washout.kernels.FitnessKernel` of a prepared trajectory on ``platform``
    (made once, kept with the reference)."""
    cache = ref.__dict__.setdefault("_fused", [])
    for plat, fk in cache:
        if plat is platform:
            return fk
    tr = ref.trajectory
    fk = k.FitnessKernel(tr.specific_force, ref.vehicle_rates, ref.reference,
                         ref.felt_reference, ref.rest, ref.thresholds,
                         [f.sos for f in ref.model.filters], platform, tr.dt)
    cache.append((platform, fk))
    return fk


def _evaluate_fused(params, ref: Reference, platform, weights, k) -> Outcome:
    """:func:`evaluate` through the fused kernel: the same stages and running sums in one
    compiled call, whose states the accumulators then read (tested equal to the stage-by-stage
    run)."""
    u, st = _fused(ref, platform, k).sums(params)
    dt = ref.trajectory.dt
    terms = _FitnessTerms(dt, ref.rest, ref.thresholds)
    _load_judge_state(st, None, terms)
    st4, st5 = kernel_constraint_values(platform, u["mx"], u["margin"])
    return Outcome(terms=terms.terms(weights), constraints=np.array([float(st4), float(st5)]))


def evaluate(params, ref: Reference, platform, weights, *, keep: bool = False,
             compiled: bool | None = None) -> Outcome:
    """The fitness stages of one (stable) parameter set on a prepared trajectory: the
    commanded motion only (no limiter), in one chunk (the optimizer's hot path): compiled,
    every stage in one call (:class:`washout.kernels.FitnessKernel`)."""
    k = _kernels(compiled, params)
    if k is not None and not keep and platform is not None and ref.trajectory.n >= 2:
        return _evaluate_fused(params, ref, platform, weights, k)
    tr = ref.trajectory
    run = Run(params, tr.dt, platform=platform, weights=weights, model=ref.model, rest=ref.rest,
              width=ref.thresholds, limit=False, judge_metrics=False, keep=keep,
              compiled=compiled, trajectory=tr)
    run.feed(tr.t, tr.specific_force, ref.vehicle_rates, ref.reference, ref.felt_reference)
    return run.finish()


def simulate(params, trajectory: Trajectory, *, platform, weights, thresholds: bool = True,
             chunk: int = CHUNK, keep: bool = True, on_chunk=None,
             compiled: bool | None = None, envelope: bool = True) -> tuple[Outcome, list]:
    """Every stage over a trajectory in chunks of ``chunk`` samples (bounded memory).

    ``on_chunk(slice, frame, reference (n, 6))`` is called after each chunk (to stream rows
    out). Returns the :class:`Outcome` (with its frames when ``keep``) and, when ``keep``, the
    reference perception chunks.
    """
    loaded = "numba" in sys.modules
    env_compiled = None if loaded or trajectory.n >= AUTO_COMPILED_ENVELOPE_MIN else False
    if compiled is None and trajectory.n < AUTO_COMPILED_MIN and not loaded:
        compiled = False
    dt = trajectory.dt
    model, rest = _model(dt)
    side = VehicleSide(model, dt, trajectory.initial_attitude, compiled=compiled)
    width = _THRESHOLDS if thresholds else np.zeros(6)
    fam = params.family is not None
    n = trajectory.n
    step = n if fam else max(1, int(chunk))
    run = Run(params, dt, platform=platform, weights=weights, model=model, rest=rest,
              width=width, keep=keep, compiled=compiled, trajectory=trajectory,
              envelope=envelope, envelope_compiled=env_compiled)
    if n > step:
        _keep_freed_memory()
    refs = []
    for i in range(0, n, step):
        s = slice(i, min(n, i + step))
        f = trajectory.specific_force[s]
        rates, r = side.run(f, trajectory.angular_velocity[s])
        frame = run.feed(trajectory.t[s], f, rates, r, dead_zone(r - rest, width))
        if keep:
            refs.append(r)
        if on_chunk is not None:
            on_chunk(s, frame, r)
        # this chunk's arrays go before the next chunk's are made: a run then needs one
        # chunk's memory, not two (fresh memory costs page faults, see CHUNK)
        del f, rates, r, frame
    return run.finish(), refs


# -- streaming -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class StepResult:
    """One sample through the streaming pipeline."""

    commanded: tuple          # head pose from the cueing
    joint: tuple | None       # commanded joint-plane pose
    limited: tuple | None     # limited (and enveloped) joint-plane pose
    acted: bool               # the limiter acted
    legs: tuple | None        # the command: the envelope's legs (or the limited pose's)
    felt_specific_force: tuple
    felt_angular_velocity: tuple
    perceived_commanded: tuple | None
    perceived: tuple | None   # of the limited motion
    enveloped: bool = False   # the envelope acted
    pose: tuple | None = None  # head pose of ``limited`` (the limited motion at the head)


class Stream:
    """The streaming twin of :class:`Run`: the same stages, one sample per :meth:`step`.

    ``judge=False`` stops after ``felt`` (the real-time loop: nothing to perceive or score);
    with ``judge=True`` the perception, metrics and fitness stages run too and
    :meth:`finish` gives the same :class:`Outcome` as the batch run. ``envelope`` as in
    :class:`Run` (:attr:`envelope` is its :class:`~washout.envelope.MotionEnvelope`, None
    without one).
    """

    def __init__(self, params, platform: StewartPlatform | None, dt: float,
                 initial_attitude=(0.0, 0.0, 0.0), *, judge: bool = False, weights=None,
                 thresholds: bool = True, envelope: bool = True):
        self.params, self.platform, self.dt = params, platform, float(dt)
        self.cue = cueing.stream(params, dt, initial_attitude)
        self.limiter = None if platform is None else PoseLimiter(platform)
        self.envelope = None if platform is None or not envelope else _envelope(platform,
                                                                                self.dt)
        self._n_env = 0
        self._offset = platform is not None and any(platform.head_offset)
        self.judge = judge
        if judge:
            self.weights = weights
            self.model = VestibularModel(dt)
            self._rest = rest_perception(self.model)
            self._width = _THRESHOLDS if thresholds else np.zeros(6)
            self._vr = self._vc = self._vl = None
            self._terms = _FitnessTerms(self.dt, self._rest, self._width)
            self._metrics = MetricsAccumulator(self.dt)
            if platform is not None:
                self._util_cmd = UtilisationAccumulator(platform, dt, compiled=False)
                self._util_lim = UtilisationAccumulator(platform, dt, compiled=False)
            self._hist = []       # the last two limited head poses
            self._acted_hist = [False, False]
            self._n_acted = 0

    def _joint(self, pose):
        return tuple(joint_pose(self.platform, pose).tolist()) if self._offset else pose

    def _head(self, pose):
        return tuple(head_pose(self.platform, pose).tolist()) if self._offset else pose

    def step(self, f, w, *, target=None, limits=None) -> StepResult:
        """One sample of vehicle specific force ``f`` and body rates ``w``. ``target`` (a head
        pose) replaces the limited pose as the envelope's target and ``limits`` its per-DOF
        limits (:meth:`washout.envelope.MotionEnvelope.step`; the real-time loop's park,
        engage and washout states), with an envelope only."""
        # cueing; its pose is the head's
        cue = self.cue.step(f, w)
        pose = tuple(cue.pose)
        joint = limited = legs = head = None
        acted = env_acted = False
        if self.platform is not None:
            # joint_pose, limiter, envelope, kinematics
            joint = self._joint(pose)
            lim, acted = self.limiter.step(joint)
            limited = tuple(lim.tolist())
            env = self.envelope
            if env is None:
                legs = tuple(self.limiter.leg_lengths(limited).tolist())
                head = self._head(limited)
            else:
                e = (env.track(limited) if target is None and limits is None
                     else env.step(self._head(limited) if target is None else target, limits))
                limited, legs, head, env_acted = tuple(env.joint), e.legs, e.pose, e.limited
                self._n_env += env_acted
        # felt (the commanded motion)
        ff, wf = _felt_step(cue.acceleration, pose[3:], cue.euler_rates)
        if not self.judge:
            return StepResult(pose, joint, limited, bool(acted), legs, ff, wf, None, None,
                              env_acted, head)
        return self._judge(f, w, cue, pose, joint, limited, bool(acted), legs, ff, wf,
                           env_acted, head)

    def _judge(self, f, w, cue, pose, joint, limited, acted, legs, ff, wf, env_acted, head):
        # felt of the limited motion, perception, metrics, fitness: one sample at a time
        fl, wl = ff, wf
        if limited is not None:
            moved = acted or env_acted
            need = moved or any(self._acted_hist)  # this sample or the two before it
            self._acted_hist = [self._acted_hist[1], moved]
            self._n_acted += acted
            prev = np.array(self._hist) if self._hist else None
            self._hist = (self._hist + [head])[-2:]
            if need:
                v, a = time_derivatives(np.array([head]), self.dt, prev)
                fl, wl = _felt_step(tuple(a[0, :3]), head[3:], tuple(v[0, 3:]))
        ref_sample = (tuple(float(v) for v in f), tuple(float(v) for v in w))
        if self._vr is None:
            self._vr = self.model.stepper(*ref_sample)
            self._vc = self.model.stepper(ff, wf)
            self._vl = self.model.stepper(fl, wl)
        rf, rw = self._vr.step(*ref_sample)
        cf, cw = self._vc.step(ff, wf)
        lf, lw = self._vl.step(fl, wl)
        ref = np.array([[*rf, *rw]])
        pc = np.array([[*cf, *cw]])
        pl = np.array([[*lf, *lw]]) if limited is not None else pc
        p = np.array([pose])
        self._metrics.update(ref, pl, p)
        self._terms.update(ref, dead_zone(ref - self._rest, self._width), pc, p)
        if self.platform is not None:
            self._util_cmd.update(np.array([joint]))
            self._util_lim.update(np.array([limited]),
                                  None if self.envelope is None else np.array([legs]))
        return StepResult(pose, joint, limited, acted, legs, ff, wf, tuple(pc[0]), tuple(pl[0]),
                          env_acted, head)

    def finish(self) -> Outcome:
        """The judged :class:`Outcome` (``judge=True`` only)."""
        if not self.judge:
            raise ParameterError("Stream.finish: the stream was built with judge=False")
        cons = np.full(2, -np.inf)
        uc = ul = None
        if self.platform is not None:
            cons = np.array([float(v) for v in self._util_cmd.constraint_values()])
            uc, ul = self._util_cmd.result(), self._util_lim.result()
        return Outcome(self._terms.terms(self.weights), cons, self._metrics.result(), uc, ul,
                       self._n_acted,
                       envelope_acted=None if self.envelope is None else self._n_env)
