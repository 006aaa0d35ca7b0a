"""Built-in manoeuvres: deterministic test trajectories for cueing algorithms.

Every scenario starts and ends at rest (``f = (0, 0, -G)``, ``w = 0``); the vehicle-like ones
hold rest for at least a second at each end, the test signals fade in from and out to rest.
Edges are raised-cosine ramps (``0.5 (1 - cos(pi s))``), so specific force and attitude are
continuous with a continuous first derivative wherever the docstring does not say otherwise.

Vehicle-like scenarios (``step``, ``braking``, ``lane-change``, ``paper``) are built kinematically
consistent: an acceleration ``a`` in the vehicle's heading frame plus Z-Y-X Euler angles with their
analytic rates give ``f = R^T (R_yaw a - g)`` and ``w = body_rates_from_euler_rates(...)``, so a
pitched or rolled cab sees the corresponding share of gravity (``f_x = a_x cos(theta) + G
sin(theta)``). The test signals ``sine`` and ``white-noise`` are six independent channels (no
attitude behind the rotation channels; gravity is not rotated).

The car body-motion gains used below are typical passenger-car values chosen for plausibility
(assumed, not taken from a source): pitch 0.3 deg per m/s^2 of longitudinal acceleration (nose
down under braking), roll 0.5 deg per m/s^2 of lateral acceleration (outward).

Examples
--------
>>> from washout.scenarios import scenario
>>> tr = scenario("braking")
>>> round(tr.duration, 1), tr.rate
(15.0, 100.0)
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from washout.conventions import (
    GRAVITY_INERTIAL,
    body_from_inertial,
    body_rates_from_euler_rates,
    inertial_from_body,
)
from washout.errors import TrajectoryError
from washout.telemetry import MAX_RESAMPLED
from washout.trajectory import Trajectory

#: Pitch of a car body per m/s^2 of longitudinal acceleration, rad (0.3 deg; assumed typical).
PITCH_GRADIENT = math.radians(0.3)
#: Roll of a car body per m/s^2 of lateral acceleration, rad (0.5 deg, outward; assumed typical).
ROLL_GRADIENT = math.radians(0.5)
#: Taper (raised-cosine fade in and out) of the ``sine`` and ``white-noise`` signals, s.
TAPER = 2.0
#: RMS of each channel of ``white-noise`` over the whole record (fx fy fz m/s^2, wx wy wz rad/s).
WHITE_NOISE_RMS = (1.0, 1.0, 0.5, 0.05, 0.05, 0.05)
#: Cut-off of the 2nd-order Butterworth low-pass that shapes ``white-noise``, Hz.
WHITE_NOISE_CUTOFF = 1.0
#: Most samples a scenario may have: as many as resampling a log may make (4e6: 1.1 h at
#: 1 kHz); a duration of 1e9 s asked for 745 GiB.
MAX_SAMPLES = MAX_RESAMPLED


# -------------------------------------------------------------------------- building blocks


def _ss(t, t0, rise):
    """Raised-cosine smooth step from 0 (``t <= t0``) to 1 (``t >= t0 + rise``)."""
    x = np.clip((t - t0) / rise, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def _ss_rate(t, t0, rise):
    """Time derivative of :func:`_ss`."""
    x = (t - t0) / rise
    inside = (x > 0) & (x < 1)
    return np.where(inside, 0.5 * np.pi / rise * np.sin(np.pi * np.clip(x, 0, 1)), 0.0)


def _ss_integral(t, t0, rise):
    """Integral of :func:`_ss` from -inf to ``t``."""
    tau = np.clip(t - t0, 0.0, rise)
    inside = 0.5 * (tau - rise / np.pi * np.sin(np.pi * tau / rise))
    return inside + np.maximum(t - t0 - rise, 0.0)


class _Signal:
    """A sum of scaled smooth steps, with its exact derivative and integral."""

    def __init__(self):
        self.steps: list[tuple[float, float, float]] = []  # (amplitude, t0, rise)

    def step(self, amplitude, t0, rise):
        self.steps.append((float(amplitude), float(t0), float(rise)))
        return self

    def pulse(self, amplitude, t_on, rise, hold, fall=None):
        """Ramp to ``amplitude`` over ``rise`` from ``t_on``, hold ``hold``, ramp back over
        ``fall``; returns the end time."""
        fall = rise if fall is None else fall
        self.step(amplitude, t_on, rise)
        self.step(-amplitude, t_on + rise + hold, fall)
        return t_on + rise + hold + fall

    def value(self, t):
        return sum((a * _ss(t, t0, r) for a, t0, r in self.steps), np.zeros_like(t))

    def rate(self, t):
        return sum((a * _ss_rate(t, t0, r) for a, t0, r in self.steps), np.zeros_like(t))

    def integral(self, t):
        return sum((a * _ss_integral(t, t0, r) for a, t0, r in self.steps), np.zeros_like(t))


def _lane_change_shape(t, t0, period):
    """One period of the sine pair ``sin(w tau) - sin(2 w tau) / 2`` from ``t0``; 0 outside.

    Returns ``(g, g', integral of g)``. ``g`` and ``g'`` are 0 at both ends (no jerk step), the
    integral is 0 after a full period (heading and lateral velocity return), the peak of ``g`` is
    ``3 sqrt(3) / 4 = 1.299`` at a third of the period, and the lateral displacement per unit
    amplitude is ``0.75 period^2 / (2 pi)``.
    """
    w = 2 * np.pi / period
    tau = t - t0
    inside = (tau > 0) & (tau < period)
    tau = np.clip(tau, 0.0, period)
    g = np.sin(w * tau) - 0.5 * np.sin(2 * w * tau)
    dg = w * np.cos(w * tau) - w * np.cos(2 * w * tau)
    ig = (1 - np.cos(w * tau)) / w - (1 - np.cos(2 * w * tau)) / (4 * w)
    return np.where(inside, g, 0.0), np.where(inside, dg, 0.0), np.where(inside, ig, 0.0)


def _time(rate, duration, default, minimum, name):
    try:
        rate = float(rate)
    except (TypeError, ValueError):
        rate = float("nan")
    if not (math.isfinite(rate) and rate > 0):
        raise TrajectoryError(f"scenario {name!r}: rate must be a positive number of Hz")
    duration = default if duration is None else duration
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        duration = float("nan")
    if not math.isfinite(duration) or duration < minimum:
        raise TrajectoryError(
            f"scenario {name!r} needs a duration of at least {minimum:g} s, got {duration!r}"
        )
    if not duration * rate < MAX_SAMPLES:  # (1e9 s asked numpy for 745 GiB)
        raise TrajectoryError(
            f"scenario {name!r}: {duration:g} s at {rate:g} Hz would make {duration * rate:.3g} "
            f"samples, more than {MAX_SAMPLES:,} (as many as resampling a log may make; see the "
            "README's limits): shorten --duration or lower --rate")
    n = int(round(duration * rate)) + 1
    if n < 2:
        raise TrajectoryError(f"scenario {name!r}: {duration:g} s at {rate:g} Hz is < 2 samples")
    return np.arange(n) / rate


def _check_seed(name, seed):
    """``seed`` as numpy takes it (an integer >= 0), or a TrajectoryError naming it."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise TrajectoryError(f"scenario {name!r}: seed: expected an integer >= 0, got "
                              f"{seed!r}")
    return int(seed)


def _ignored_seed(name, seed):
    if seed is not None:
        warnings.warn(f"scenario {name!r} is deterministic: seed {seed!r} ignored", stacklevel=3)


#: Rows per block when a long scenario is built (its rotation matrices stay a few MB).
_BLOCK = 65_536


def _vehicle(t, accel, euler, euler_rates, name):
    """Trajectory of a cab with heading-frame acceleration and Z-Y-X attitude (see module doc).

    Built block by block, so an hour at 1 kHz never holds (N, 3, 3) rotation matrices."""
    n = t.size
    f = np.empty((n, 3))
    w = np.empty((n, 3))
    for i in range(0, n, _BLOCK):
        s = slice(i, i + _BLOCK)
        heading = np.zeros_like(euler[s])
        heading[:, 2] = euler[s, 2]
        a_inertial = inertial_from_body(heading, accel[s])
        f[s] = body_from_inertial(euler[s], a_inertial - GRAVITY_INERTIAL)
        w[s] = body_rates_from_euler_rates(euler[s], euler_rates[s])
    return Trajectory(t, f, w, name=name)


def _car_attitude(t, ax: _Signal | None, ay_parts=(), yaw_extra=None, roll_extra=None,
                  pitch_extra=None):
    """Heading-frame acceleration, Euler angles and rates of a car (see module doc)."""
    n = t.size
    accel = np.zeros((n, 3))
    euler = np.zeros((n, 3))
    rates = np.zeros((n, 3))
    if ax is not None:
        accel[:, 0] = ax.value(t)
        euler[:, 1] = PITCH_GRADIENT * accel[:, 0]
        rates[:, 1] = PITCH_GRADIENT * ax.rate(t)
    for amplitude, t0, period, speed in ay_parts:
        g, dg, ig = _lane_change_shape(t, t0, period)
        accel[:, 1] += amplitude * g
        euler[:, 0] += -ROLL_GRADIENT * amplitude * g
        rates[:, 0] += -ROLL_GRADIENT * amplitude * dg
        euler[:, 2] += amplitude * ig / speed  # yaw rate = a_y / V (no side slip)
        rates[:, 2] += amplitude * g / speed
    for j, extra in ((0, roll_extra), (1, pitch_extra), (2, yaw_extra)):
        if extra is not None:
            euler[:, j] += extra.integral(t)
            rates[:, j] += extra.value(t)  # the extra signals are Euler-angle rates
    return accel, euler, rates


# ------------------------------------------------------------------------------- scenarios


def step(*, rate: float = 100.0, duration: float | None = None, seed=None) -> Trajectory:
    """Sustained surge step and release, then rest to show the washout.

    Surge acceleration 2 m/s^2: raised-cosine onset over 0.5 s from t = 1 s, held 10 s, released
    over 0.5 s (back at rest at t = 12 s); no attitude change, so ``f = (a_x, 0, -G)``. Default
    duration 30 s (minimum 13 s). ``seed`` is ignored.
    """
    _ignored_seed("step", seed)
    t = _time(rate, duration, 30.0, 13.0, "step")
    accel = np.zeros((t.size, 3))
    accel[:, 0] = _Signal().step(2.0, 1.0, 0.5).step(-2.0, 11.5, 0.5).value(t)
    zeros = np.zeros_like(accel)
    return _vehicle(t, accel, zeros, zeros, "step")


def braking(*, rate: float = 100.0, duration: float | None = None, seed=None) -> Trajectory:
    """A car braking from 72 km/h to a stop at about 0.5 g, with the body's nose-down dive.

    Longitudinal acceleration -5 m/s^2: raised-cosine onset over 0.5 s from t = 1 s, held 3.5 s,
    released over 0.5 s (at rest from t = 5.5 s; speed lost 5 * 4 = 20 m/s). Pitch follows the
    deceleration quasi-statically, ``theta = 0.3 deg/(m/s^2) * a_x`` (-1.5 deg at full braking),
    so the pitch rate is a negative pulse at onset and a positive one at release (peak about
    4.7 deg/s) and ``f_x = a_x cos(theta) + G sin(theta)`` (about -5.26 m/s^2 held). Default
    duration 15 s (minimum 7 s). ``seed`` is ignored.
    """
    _ignored_seed("braking", seed)
    t = _time(rate, duration, 15.0, 7.0, "braking")
    ax = _Signal()
    ax.pulse(-5.0, 1.0, 0.5, 3.5)
    return _vehicle(t, *_car_attitude(t, ax), "braking")


def low_amplitude(*, rate: float = 100.0, duration: float | None = None, seed=None) -> Trajectory:
    """Staircases of small accelerations, below the paper's 1.5 m/s^2 fuzzy-gain threshold.

    Four staircases 0 -> 0.3 -> 0.6 -> 1.0 -> 0.6 -> 0.3 -> 0 m/s^2 (each transition a 0.5 s
    raised cosine, each level held 2 s, 13 s per staircase): surge up from t = 2 s, surge
    negative (deceleration) from t = 17 s, sway positive from t = 32 s, sway negative from
    t = 47 s; pure translation (no attitude, ``w = 0``), so ``|f - f_rest| <= 1.0 m/s^2``.
    Default duration 62 s (minimum 61 s). ``seed`` is ignored.
    """
    _ignored_seed("low-amplitude", seed)
    t = _time(rate, duration, 62.0, 61.0, "low-amplitude")
    accel = np.zeros((t.size, 3))
    increments = (0.3, 0.3, 0.4, -0.4, -0.3, -0.3)
    for axis, sign, start in ((0, 1, 2.0), (0, -1, 17.0), (1, 1, 32.0), (1, -1, 47.0)):
        s = _Signal()
        for k, inc in enumerate(increments):
            s.step(sign * inc, start + 2.5 * k, 0.5)
        accel[:, axis] += s.value(t)
    zeros = np.zeros_like(accel)
    return _vehicle(t, accel, zeros, zeros, "low-amplitude")


#: ``sine``: channel -> (amplitude, frequency in Hz); fx fy fz in m/s^2, wx wy wz in rad/s.
SINE_CHANNELS = {
    "fx": (1.0, 0.2),
    "fy": (1.0, 0.3),
    "fz": (0.5, 0.5),
    "wx": (0.1, 0.25),
    "wy": (0.1, 0.4),
    "wz": (0.15, 0.15),
}


def _taper(t):
    end = t[-1]
    return _ss(t, t[0], TAPER) - _ss(t, end - TAPER, TAPER)


def sine(*, rate: float = 100.0, duration: float | None = None, seed=None) -> Trajectory:
    """Six independent sinusoids, one frequency per channel, faded in and out.

    Channel ``A sin(2 pi f t)`` times a raised-cosine envelope (2 s fade in from t = 0, 2 s fade
    out to the end): surge 1.0 m/s^2 at 0.2 Hz, sway 1.0 m/s^2 at 0.3 Hz, heave 0.5 m/s^2 at
    0.5 Hz, roll rate 0.1 rad/s at 0.25 Hz, pitch rate 0.1 rad/s at 0.4 Hz, yaw rate 0.15 rad/s at
    0.15 Hz (:data:`SINE_CHANNELS`); 0.15-0.5 Hz is where the classical filters' corners lie.
    ``f = f_rest + (fx, fy, fz)``; gravity is not rotated. Default duration 40 s (minimum 5 s).
    ``seed`` is ignored.
    """
    _ignored_seed("sine", seed)
    t = _time(rate, duration, 40.0, 5.0, "sine")
    env = _taper(t)
    x = np.column_stack(
        [a * np.sin(2 * np.pi * fr * t) * env for a, fr in SINE_CHANNELS.values()]
    )
    return Trajectory(t, x[:, :3] - GRAVITY_INERTIAL, x[:, 3:], name="sine")


#: ``lane-change``: speed (m/s), period of each lane change (s), lateral offset (m).
LANE_CHANGE = {"speed": 20.0, "period": 3.5, "offset": 3.5}


def _lane_change_parts(t_first, t_back):
    period, offset, speed = LANE_CHANGE["period"], LANE_CHANGE["offset"], LANE_CHANGE["speed"]
    amplitude = offset * 2 * np.pi / (0.75 * period**2)
    return ((-amplitude, t_first, period, speed), (amplitude, t_back, period, speed))


def lane_change(*, rate: float = 100.0, duration: float | None = None, seed=None) -> Trajectory:
    """A double lane change at 72 km/h: out to the left lane and back.

    Each lane change is one period (3.5 s) of the sine pair ``A (sin(w tau) - sin(2 w tau) / 2)``
    of lateral acceleration, with ``A = 2.39 m/s^2`` for a 3.5 m offset (peak 3.11 m/s^2; zero
    jerk at both ends): to the left (negative y first) from t = 2 s, straight 2.5 s in the left
    lane, back from t = 8 s, at rest from t = 11.5 s. Kinematic, no side slip: yaw rate
    ``a_y / V`` with V = 20 m/s (peak 8.9 deg/s, heading back to 0 after each change); outward
    body roll ``-0.5 deg/(m/s^2) * a_y`` (peak 1.56 deg) with its rate; constant speed. Default
    duration 15 s (minimum 12.5 s). ``seed`` is ignored.
    """
    _ignored_seed("lane-change", seed)
    t = _time(rate, duration, 15.0, 12.5, "lane-change")
    accel, euler, rates = _car_attitude(t, None, _lane_change_parts(2.0, 8.0))
    return _vehicle(t, accel, euler, rates, "lane-change")


def white_noise(*, rate: float = 100.0, duration: float | None = None, seed=None) -> Trajectory:
    """Low-pass filtered white noise on all six channels (the paper's Fig. 10 kind of input).

    Gaussian white noise from ``numpy.random.default_rng(seed)`` (default seed 0), shape
    ``(N, 6)``, filtered forward and backward (``scipy.signal.sosfiltfilt``, zero phase) by a
    2nd-order Butterworth low-pass at 1 Hz, multiplied by a 2 s raised-cosine fade in and out, then
    scaled so each channel's RMS over the whole record is exactly :data:`WHITE_NOISE_RMS`: fx, fy
    1.0 m/s^2, fz 0.5 m/s^2, wx, wy, wz 0.05 rad/s. Independent channels, gravity not rotated.
    Default duration 60 s (minimum 5 s); the rate must exceed 2 Hz.
    """
    from scipy.signal import butter, sosfiltfilt

    t = _time(rate, duration, 60.0, 5.0, "white-noise")
    if rate <= 2 * WHITE_NOISE_CUTOFF:
        raise TrajectoryError(
            f"scenario 'white-noise' needs a rate above {2 * WHITE_NOISE_CUTOFF:g} Hz, got {rate}"
        )
    seed = _check_seed("white-noise", seed)
    rng = np.random.default_rng(0 if seed is None else seed)
    x = rng.standard_normal((t.size, 6))
    sos = butter(2, WHITE_NOISE_CUTOFF, btype="low", fs=float(rate), output="sos")
    taper = _taper(t)
    y = np.empty((t.size, 6))
    for j in range(6):  # a channel at a time: a long record holds no (N, 6) temporaries
        y[:, j] = sosfiltfilt(sos, x[:, j]) * taper
    del x, taper
    y *= np.asarray(WHITE_NOISE_RMS) / np.sqrt(np.einsum("ij,ij->j", y, y) / t.size)
    f = y[:, :3] - GRAVITY_INERTIAL
    w = y[:, 3:].copy()
    del y
    return Trajectory(t, f, w, name="white-noise")


def paper(*, rate: float = 100.0, duration: float | None = None, seed=None) -> Trajectory:
    """A 60 s composite for comparing parameter sets, below and above the 1.5 m/s^2 threshold.

    A car-like sequence (pitch 0.3 deg/(m/s^2) of a_x, roll 0.5 deg/(m/s^2) of a_y, see module
    doc), every edge a raised cosine:

    - surge +0.5 m/s^2 from t = 2 s (rise 0.5 s, hold 3 s, fall 0.5 s), below the threshold;
    - surge +1.0 m/s^2 from t = 7 s (same shape), below;
    - surge +2.0 m/s^2 from t = 12 s (same shape), above;
    - surge -2.5 m/s^2 (braking) from t = 17.5 s (rise 0.5 s, hold 2.5 s, fall 0.5 s), above;

    (The high-amplitude phases are what a +-0.25 m platform can partly render with onset cues
    and tilt: the paper's own maximum errors, 0.65 and 0.35 m/s^2, suggest a manoeuvre of this
    size rather than emergency braking.)
    - a double lane change as in :func:`lane_change` from t = 23 s and back from t = 29 s
      (peak sway about 3.4 m/s^2, roll and yaw rates);
    - rate doublets (a +pulse then a -pulse, each 0.3 s rise, 0.7 s hold, 0.3 s fall, so the
      angle returns to 0): roll rate 0.05 rad/s from t = 35 s, pitch rate 0.05 rad/s from
      t = 39 s, yaw rate 0.1 rad/s from t = 43 s (roll and pitch tilt gravity into f);
    - a heave doublet (a road crest): +1.0 then -1.0 m/s^2 vertical acceleration from t = 48 s
      (each 0.5 s rise, 1 s hold, 0.5 s fall);
    - rest from t = 52 s.

    Default duration 60 s (minimum 53 s). ``seed`` is ignored.
    """
    _ignored_seed("paper", seed)
    t = _time(rate, duration, 60.0, 53.0, "paper")
    ax = _Signal()
    ax.pulse(0.5, 2.0, 0.5, 3.0)
    ax.pulse(1.0, 7.0, 0.5, 3.0)
    ax.pulse(2.0, 12.0, 0.5, 3.0)
    ax.pulse(-2.5, 17.5, 0.5, 2.5)
    roll, pitch, yaw = _Signal(), _Signal(), _Signal()
    for sig, amp, start in ((roll, 0.05, 35.0), (pitch, 0.05, 39.0), (yaw, 0.1, 43.0)):
        end = sig.pulse(amp, start, 0.3, 0.7)
        sig.pulse(-amp, end, 0.3, 0.7)
    accel, euler, rates = _car_attitude(
        t, ax, _lane_change_parts(23.0, 29.0), yaw_extra=yaw, roll_extra=roll, pitch_extra=pitch
    )
    heave = _Signal()
    end = heave.pulse(1.0, 48.0, 0.5, 1.0)
    heave.pulse(-1.0, end, 0.5, 1.0)
    accel[:, 2] += heave.value(t)
    return _vehicle(t, accel, euler, rates, "paper")


#: name -> (function, one-line description).
SCENARIOS = {
    "step": (step, "surge step 2 m/s^2 held 10 s, then 18 s at rest to show the washout (30 s)"),
    "braking": (braking, "car braking 72 km/h to stop at -5 m/s^2 with nose-down pitch (15 s)"),
    "low-amplitude": (
        low_amplitude,
        "surge and sway staircases 0.3/0.6/1.0 m/s^2, below the 1.5 m/s^2 threshold (62 s)",
    ),
    "sine": (sine, "independent sinusoids on six channels at 0.15-0.5 Hz, faded in/out (40 s)"),
    "lane-change": (
        lane_change,
        "double lane change at 72 km/h: lateral accel. 3.1 m/s^2 peak, roll and yaw (15 s)",
    ),
    "white-noise": (
        white_noise,
        "1 Hz low-pass white noise on six channels, RMS 1/1/0.5 m/s^2, 0.05 rad/s, seeded (60 s)",
    ),
    "paper": (
        paper,
        "composite: surge 0.5/1.0/2.0/-2.5 m/s^2, lane change, rate and heave doublets (60 s)",
    ),
}


# -- race (added for the mpc family, issue 12) --------------------------------------------------

#: Speed assumed through the corners of ``race`` (yaw rate = a_y / V), m/s (assumed).
RACE_CORNER_SPEED = 30.0


def race(*, rate: float = 100.0, duration: float | None = None, seed=None) -> Trajectory:
    """A race-lap-like sequence: 1.4 g braking, 1.5 g corners and 3 g kerb spikes (34 s).

    Made up to be beyond what classical washout fits on a hexapod (issue 12: a sim-racing lap
    brakes at 1.4 g with spikes to 3.3 g); car body motion as in the module doc (pitch 0.3
    deg/(m/s^2), roll 0.5 deg/(m/s^2)), corners at :data:`RACE_CORNER_SPEED` (yaw rate a_y / V):

    - accelerate +6 m/s^2 from t = 2 s (rise 0.5 s, hold 4 s, fall 0.5 s);
    - brake -1.4 g from t = 8 s (rise 0.2 s, hold 2 s, fall 0.3 s);
    - right-hand corner +1.5 g lateral from t = 11 s (rise 0.5 s, hold 3 s, fall 0.5 s), with
      kerb spikes (0.03 s up, 0.03 s down) to 3 g: vertical (2 g on top of gravity) at
      t = 12.5 and 13 s, lateral (1.5 g on top of the corner) at t = 14 s;
    - accelerate +5 m/s^2 from t = 16 s (rise 0.5, hold 3, fall 0.5 s);
    - brake -1.4 g from t = 21 s (rise 0.2, hold 1.5, fall 0.3 s);
    - left-hand corner -1.5 g from t = 24 s (rise 0.5, hold 3, fall 0.5 s) with a vertical
      spike at t = 25.5 s and a lateral one to -3 g at t = 26.5 s;
    - rest from t = 28.5 s. Default duration 34 s (minimum 30 s). ``seed`` is ignored.
    """
    _ignored_seed("race", seed)
    t = _time(rate, duration, 34.0, 30.0, "race")
    g = float(GRAVITY_INERTIAL[2])
    ax, corner, spikes, az = _Signal(), _Signal(), _Signal(), _Signal()
    ax.pulse(6.0, 2.0, 0.5, 4.0)
    ax.pulse(-1.4 * g, 8.0, 0.2, 2.0, 0.3)
    ax.pulse(5.0, 16.0, 0.5, 3.0)
    ax.pulse(-1.4 * g, 21.0, 0.2, 1.5, 0.3)
    corner.pulse(1.5 * g, 11.0, 0.5, 3.0)
    corner.pulse(-1.5 * g, 24.0, 0.5, 3.0)
    for t0 in (12.5, 13.0, 25.5):  # vertical: -G - 2 g = 3 g felt (z down: upward kick)
        az.pulse(-2.0 * g, t0, 0.03, 0.0)
    spikes.pulse(1.5 * g, 14.0, 0.03, 0.0)   # on top of the 1.5 g corner: 3 g
    spikes.pulse(-1.5 * g, 26.5, 0.03, 0.0)
    yaw, roll = _Signal(), _Signal()
    for a, t0, rise in corner.steps:  # body roll and yaw rate follow the corner, not the kerbs
        yaw.steps.append((a / RACE_CORNER_SPEED, t0, rise))
        roll.steps.append((-ROLL_GRADIENT * a, t0, rise))
    accel, euler, rates = _car_attitude(t, ax, yaw_extra=yaw)
    accel[:, 1] = corner.value(t) + spikes.value(t)
    accel[:, 2] = az.value(t)
    euler[:, 0] = roll.value(t)
    rates[:, 0] = roll.rate(t)
    return _vehicle(t, accel, euler, rates, "race")


SCENARIOS["race"] = (race, "race-lap-like: 1.4 g braking, 1.5 g corners, 3 g kerb spikes (34 s)")


def scenario(name: str, *, rate: float = 100.0, duration: float | None = None,
             seed: int | None = None) -> Trajectory:
    """The built-in scenario ``name`` (see :data:`SCENARIOS`) sampled at ``rate`` Hz.

    ``duration`` (s) overrides the default length (fixed manoeuvres are padded with rest; too
    short raises); ``seed`` is used by ``white-noise`` only (default 0).
    """
    key = str(name).strip().lower().replace("_", "-")
    if key not in SCENARIOS:
        raise TrajectoryError(
            f"unknown scenario {name!r}: expected one of {', '.join(SCENARIOS)}"
        )
    return SCENARIOS[key][0](rate=rate, duration=duration, seed=seed)
