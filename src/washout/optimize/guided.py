"""Guided fireworks: GFWA, LoT-FWA and CM-FWA (the default), as engines of
:class:`washout.optimize.FireworksOptimizer`.

Everything runs in the unit box ``[0, 1]^d`` like the rest of :mod:`washout.optimize`; amplitudes
and step sizes are fractions of each parameter's range. Rankings use Deb's rules
(:mod:`washout.optimize.constraints`), so constraints need no penalty factor.

Sources (summaries and formulas in ``/work/shared/reference/fireworks.md``):

- GFWA: J. Li, S. Zheng and Y. Tan, "The Effect of Information Utilization: Introducing a Novel
  Guiding Spark in the Fireworks Algorithm", IEEE TEVC 21(1), 2017. Explosion sparks uniform in
  the box ``X +- A`` on every dimension; after they are evaluated, the guiding vector
  ``Delta = mean(best sigma*lambda sparks) - mean(worst sigma*lambda sparks)``, sigma = 0.2, and
  the guiding spark ``X + Delta``; dynamic amplitude x1.2 when the firework improved, x0.9
  otherwise; the next firework is the best of {firework, sparks, guiding spark}.
- LoT-FWA: J. Li and Y. Tan, "Loser-Out Tournament-Based Fireworks Algorithm for Multimodal
  Function Optimization", IEEE TEVC 22(5), 2018. Several GFWA fireworks, each selecting its own
  successor; a firework with improvement ``I > 0`` this generation that, extrapolated over the
  generations left, cannot reach the best (``f - I (T_max - t) > f_best``) is restarted at a
  random point with the initial amplitude. Defaults 5 fireworks, 300 sparks per generation in
  all, sigma = 0.2, initial amplitude the whole range. The authors' reference code
  (cilatpku/firework-algorithm, ``LoTFWA.py``) was read to check this reading: it never
  restarts a firework with ``I = 0`` (done so here), and its guiding vector, as stored, is
  mean(worst) - mean(best), the opposite of the paper for minimisation; the paper's sign is used.
- CMA-ES, for the core firework of CM-FWA: N. Hansen, "The CMA Evolution Strategy: A Tutorial",
  arXiv:1604.00772 (2016), default parameters of its Table 1 (``lambda = 4 + floor(3 ln d)``,
  ``mu = lambda / 2``, log weights, active negative weights), and IPOP restarts with a
  doubled population (A. Auger and N. Hansen, "A Restart CMA Evolution Strategy With Increasing
  Population Size", IEEE CEC 2005, pp. 1769-1776).

CM-FWA (covariance-matrix fireworks, ``method="cmfwa"``) is this package's own combination and
the default of :func:`washout.optimize.minimize`. It is LoT-FWA's framework in which the core
firework (firework 0) explodes with sparks drawn from a CMA-adapted Gaussian ``N(m, s^2 C)``
instead of the uniform box, the other fireworks are GFWA fireworks with the loser-out
tournament. Departures from the sources, each measured in ``docs/benchmarks-fireworks.md`` and
``docs/benchmarks-tuning.md``:

- The core firework's spark count follows CMA-ES (``4 + floor(3 ln d)``, about 13 at d = 27),
  not the 60 of LoT-FWA, so that a budget of ~1500 evaluations still gives ~100 generations.
- The core samples in an unbounded internal space and each spark is that sample mapped into
  the box by pycma's linear-quadratic transformation (:func:`linquad`: identity inside, a
  quadratic zone of width 0.05 at each bound, mirrored and periodic outside; option
  ``boundary="mirror"`` for a plain mirror); the CMA update uses the internal samples, so the
  bounds do not distort the step-size and covariance statistics. Measured on the washout
  problem (``docs/benchmarks-tuning.md``): clipping the sparks and updating with the clipped
  steps (the first version) and a plain mirror both converged less reliably than pycma; the
  difference was the boundary handling (pycma with a plain mirror did as badly) and not Deb's
  rules (CM-FWA on the penalised score gave the same values).
- The covariance update is the active one (negative weights for the worse half of the sparks,
  Hansen 2016, as pycma's default; option ``active``).
- The core is restarted, IPOP-style with a doubled spark count and a uniform random mean, when
  its step size collapses (``s sqrt(max eig C) < tol_x``), when the best value of its
  generations has not changed by more than ``tol_fun`` (relative) over
  ``10 + ceil(30 d / lambda)`` generations, or when ``cond(C) > 1e14``. It is never a loser.
- Budget-aware end phase (option ``end_phase``, this package's, not IPOP's): when a restart
  comes with less budget left than the next IPOP run is expected to need (the evaluations of
  the last IPOP run times ``popsize_growth``), the core restarts instead at the incumbent (the
  best point of all runs) with the default spark count and the small step ``local_sigma``
  (0.05 of each range), so the end of the budget refines the best point rather than starting
  a run that cannot catch up. Measured in ``docs/benchmarks-tuning.md``.
- Option ``restart_mean`` (this package's): ``"random"`` (the default, IPOP as published: a
  uniform random mean) or ``"incumbent"``: IPOP's restarts keep the doubled spark count but
  start at the incumbent with the step ``restart_sigma`` (default ``sigma0``), searching the
  neighbourhood of the best point found for other basins. Measured on the tuning problem in
  ``docs/benchmarks-tuning.md``.
- Coordinate sweeps (option ``sweep = k``, this package's; 0, the optimizer's default, turns
  them off; ``washout.tuning.TUNING_OPTIONS`` turns them on): before each restart of the core,
  and once when ``sweep_at`` of the budget is spent, the best point of the core's run is
  evaluated with one coordinate at a time set to ``k`` stratified random values of its whole
  range (``d k`` points, one batch). If one is better (Deb's rules) the sweep is repeated from
  it (``sweep_rounds`` sweeps at most) and the core restarts there with the default spark count
  and the step ``sweep_sigma`` (default ``local_sigma``); otherwise the planned restart (or the
  current run) goes on. Why: on the washout tuning problem the converged core sits in a corner
  of the box with a much better value at the far end of single coordinates (the paper
  scenario, classical space: the heave high-pass ``omega_n`` from its upper to near its lower
  bound takes J from 10.97 to 10.60), a valley that no Gaussian step of a converged CMA run
  reaches and IPOP's random restarts do not find (``docs/benchmarks-tuning.md``). A sweep is
  the one-dimensional global search of coordinate descent; ``sweep_at`` gives budgets too
  small for a restart one.
- Exploration runs (option ``explore = E``, this package's; 0, the optimizer's default, turns
  them off; ``washout.tuning.TUNING_OPTIONS`` turns them on): a restart that is not the end
  phase's starts, instead of IPOP's larger population, a short run from a uniform random point
  with the default spark count and the step ``explore_sigma`` (default ``sigma0``), stopped
  after ``E`` evaluations (or earlier by the usual tests). Such runs follow one another while
  the end-phase test allows (the budget left is at least ``popsize_growth`` times the last
  run's evaluations); each basin's best point stays in the incumbent and the end phase refines
  the best. With sweeps, the sweep before an exploration run starts from the best point of the
  run that ended; if it improves on it after the first (uncapped) run, the improved point is
  refined by a run capped at ``E`` instead of the exploration run, as above, and after an
  exploration run it is only kept in the incumbent (otherwise every sweep's small gain would
  start another refinement and no exploration would run). Why: on the washout tuning problem
  (classical space, paper scenario) the run from the preset and IPOP's large-population
  restarts end in one corner of the box (J 10.97, 10.20 after sweeps), while short small-step
  runs from random points end in a better basin (J 9.3-9.9) in about one case of five; the
  budget of one long refinement buys several such tries (``docs/benchmarks-tuning.md``,
  "Exploration runs").
- The default is ``n_fireworks = 1`` (core only, i.e. CMA-ES with Deb's rules and IPOP
  restarts); ``n_fireworks > 1`` adds auxiliary GFWA fireworks with the loser-out tournament,
  each with as many sparks as the core. On the shifted functions at d = 10 (100 000
  evaluations, seeds 0-2, ``docs/benchmarks-fireworks.md``) they changed Sphere, Rosenbrock,
  Ackley and Griewank only near rounding level and made Rastrigin worse (median 0.04 and 0.99
  with 3 and 5 fireworks, 0 with one); on the tuning problem they were not measured, and at
  budgets of ~1500 evaluations every auxiliary firework takes its share from the core.
- GFWA/LoT-FWA here: an out-of-range explosion coordinate is redrawn uniformly (as EFWA and the
  reference code); the guiding spark is clipped into the box (the reference code does not map
  it); a restarted firework's new position is evaluated with its first sparks, in the next
  generation, instead of in a batch of its own.
- The guiding spark needs the evaluated explosion sparks, so one generation of GFWA/LoT-FWA is
  two :meth:`~washout.optimize.FireworksOptimizer.ask` batches: the explosion sparks, then one
  guiding spark per firework.
"""

from __future__ import annotations

import math

import numpy as np

from washout.optimize.constraints import deb_argsort, deb_better, deb_fitness

__all__ = ["ENGINE_METHODS", "ENGINE_OPTIONS", "GuidedEngine"]

ENGINE_METHODS = ("gfwa", "lotfwa", "cmfwa")

_GUIDED = {
    "feasibility_tol": 0.0,
    "amplitude_init": 1.0,   # the whole range (Li & Tan 2018)
    "c_a": 1.2,              # amplitude x c_a on improvement (Zheng et al. 2014; Li et al. 2017)
    "c_r": 0.9,              # x c_r otherwise
    "sigma_guide": 0.2,      # fraction of sparks on each side of the guiding vector
}

ENGINE_OPTIONS = {
    # GFWA: one firework, lambda = 200 (Li, Zheng & Tan 2017, section V; "verify" in fireworks.md)
    "gfwa": dict(_GUIDED, n_fireworks=1, n_sparks=200),
    # LoT-FWA: 5 fireworks, 300 sparks in all (Li & Tan 2018; reference code defaults)
    "lotfwa": dict(_GUIDED, n_fireworks=5, n_sparks=300),
    # CM-FWA (this package): core CMA firework + (n_fireworks - 1) GFWA fireworks with loser-out
    "cmfwa": dict(_GUIDED, n_fireworks=1, n_sparks=None, sigma0=0.3, popsize=None,
                  restarts=True, popsize_growth=2.0, tol_x=1e-12, tol_fun=1e-12, active=True,
                  boundary="linquad", end_phase=True, local_sigma=0.05,
                  restart_mean="random", restart_sigma=None, sweep=0, sweep_rounds=3,
                  sweep_sigma=None, sweep_at=None, explore=0, explore_sigma=None),
}


def validate_options(method, opts):
    """Raise ValueError naming the first bad engine option; return ``opts`` normalised."""
    for key in ("n_fireworks",):
        v = opts[key]
        if int(v) != v or v < 1:
            raise ValueError(f"options[{key!r}]: expected a positive integer, got {v!r}")
        opts[key] = int(v)
    for key in ("n_sparks", "popsize"):
        if key in opts and opts[key] is not None:
            v = opts[key]
            if int(v) != v or v < (2 if key == "popsize" else 1):
                raise ValueError(f"options[{key!r}]: expected None or an integer >= "
                                 f"{2 if key == 'popsize' else 1}, got {v!r}")
            opts[key] = int(v)
    if method != "cmfwa" and opts["n_sparks"] is None:
        raise ValueError("options['n_sparks']: expected a positive integer, got None")
    if not (opts["c_a"] >= 1.0 and 0.0 < opts["c_r"] <= 1.0 and opts["amplitude_init"] > 0):
        raise ValueError("options c_a, c_r, amplitude_init: expected c_a >= 1, 0 < c_r <= 1, "
                         f"init > 0, got {opts['c_a']!r}, {opts['c_r']!r}, "
                         f"{opts['amplitude_init']!r}")
    if not 0.0 < opts["sigma_guide"] <= 0.5:
        raise ValueError(f"options['sigma_guide']: expected 0 < sigma <= 0.5, got "
                         f"{opts['sigma_guide']!r}")
    if method == "cmfwa":
        if opts["boundary"] not in ("linquad", "mirror"):
            raise ValueError(f"options['boundary']: expected 'linquad' or 'mirror', got "
                             f"{opts['boundary']!r}")
        if not opts["sigma0"] > 0:
            raise ValueError(f"options['sigma0']: expected > 0, got {opts['sigma0']!r}")
        if not opts["local_sigma"] > 0:
            raise ValueError(f"options['local_sigma']: expected > 0, got {opts['local_sigma']!r}")
        if opts["restart_mean"] not in ("random", "incumbent"):
            raise ValueError(f"options['restart_mean']: expected 'random' or 'incumbent', got "
                             f"{opts['restart_mean']!r}")
        if opts["restart_sigma"] is not None and not opts["restart_sigma"] > 0:
            raise ValueError(f"options['restart_sigma']: expected None or > 0, got "
                             f"{opts['restart_sigma']!r}")
        for key in ("sweep", "sweep_rounds"):
            v = opts[key]
            if isinstance(v, bool) or int(v) != v or v < (0 if key == "sweep" else 1):
                raise ValueError(f"options[{key!r}]: expected an integer >= "
                                 f"{0 if key == 'sweep' else 1}, got {v!r}")
            opts[key] = int(v)
        if opts["sweep_sigma"] is not None and not opts["sweep_sigma"] > 0:
            raise ValueError(f"options['sweep_sigma']: expected None or > 0, got "
                             f"{opts['sweep_sigma']!r}")
        if opts["sweep_at"] is not None and not 0.0 < opts["sweep_at"] < 1.0:
            raise ValueError(f"options['sweep_at']: expected None or a fraction of the budget "
                             f"in (0, 1), got {opts['sweep_at']!r}")
        v = opts["explore"]
        if isinstance(v, bool) or int(v) != v or v < 0:
            raise ValueError(f"options['explore']: expected an integer >= 0 (evaluations of "
                             f"each exploration run; 0: none), got {v!r}")
        opts["explore"] = int(v)
        if opts["explore_sigma"] is not None and not opts["explore_sigma"] > 0:
            raise ValueError(f"options['explore_sigma']: expected None or > 0, got "
                             f"{opts['explore_sigma']!r}")
        if not opts["popsize_growth"] >= 1.0:
            raise ValueError(f"options['popsize_growth']: expected >= 1, got "
                             f"{opts['popsize_growth']!r}")
    return opts


def mirror(X):
    """Fold points into the unit box by mirroring at its faces (period 2 in each coordinate)."""
    X = np.mod(X, 2.0)
    return np.where(X > 1.0, 2.0 - X, X)


#: Widths of the quadratic zones of :func:`linquad` at the lower and upper bound of [0, 1]:
#: pycma's ``BoxConstraintsLinQuadTransformation`` gives 0.05 at both bounds of [0, 1] (checked
#: against pycma 4.6 in tests/test_optimize.py).
_AL, _AU = 0.05, 0.05


def linquad(X):
    """Map points into the unit box: identity inside ``[a_l, 1 - a_u]``, quadratic within
    ``a_l`` / ``a_u`` of a bound (so the bound itself is reached with zero slope), periodic and
    mirrored outside. The transformation of pycma's ``BoundTransform`` (N. Hansen, pycma,
    ``cma.transformations.BoxConstraintsLinQuadTransformation``), written here for [0, 1]."""
    lb, ub, al, au = 0.0, 1.0, _AL, _AU
    r = 2.0 * (ub - lb + al + au)                 # period
    start = lb - 2.0 * al - (ub - lb) / 2.0
    X = X - r * np.floor((X - start) / r)         # shift into one period
    X = np.where(X > ub + au, X - 2.0 * (X - ub - au), X)   # mirror into [lb - al, ub + au]
    X = np.where(X < lb - al, X + 2.0 * (lb - al - X), X)
    lo = X < lb + al
    hi = X > ub - au
    X = np.where(lo, lb + (X - (lb - al)) ** 2 / (4.0 * al), X)
    X = np.where(hi, ub - (X - (ub + au)) ** 2 / (4.0 * au), X)
    return np.clip(X, 0.0, 1.0)


def linquad_inverse(Y):
    """A preimage under :func:`linquad` of points of the unit box (inside ``[a_l, 1 - a_u]``
    the point itself, in the quadratic zones the root in ``[-a_l, a_l]`` / ``[1 - a_u,
    1 + a_u]``)."""
    Y = np.clip(np.asarray(Y, dtype=float), 0.0, 1.0)
    X = np.where(Y < _AL, -_AL + np.sqrt(4.0 * _AL * Y), Y)
    return np.where(Y > 1.0 - _AU, 1.0 + _AU - np.sqrt(4.0 * _AU * (1.0 - Y)), X)


class _CMA:
    """The core firework's CMA-ES state (Hansen 2016, Table 1; ``active``: its negative weights
    for the worse half of the samples, Jastrebski & Arnold 2006, as in pycma's default)."""

    def __init__(self, d, lam, mean, sigma, active=True):
        self.d, self.lam, self.active = d, int(lam), bool(active)
        mu = self.lam // 2
        wp = math.log((self.lam + 1) / 2) - np.log(np.arange(1, self.lam + 1))
        self.w = wp[:mu] / wp[:mu].sum()   # recombination weights of the mean
        self.mueff = 1.0 / np.sum(self.w ** 2)
        me = self.mueff
        self.cs = (me + 2) / (d + me + 5)
        self.ds = 1 + 2 * max(0.0, math.sqrt((me - 1) / (d + 1)) - 1) + self.cs
        self.cc = (4 + me / d) / (d + 4 + 2 * me / d)
        self.c1 = 2 / ((d + 1.3) ** 2 + me)
        self.cmu = min(1 - self.c1, 2 * (me - 2 + 1 / me) / ((d + 2) ** 2 + me))
        # covariance weights over all lambda samples (Hansen 2016, eq. 53 and Table 1)
        wc = np.zeros(self.lam)
        wc[:mu] = self.w
        neg = wp[mu:]
        if self.active and neg.size and np.sum(np.abs(neg)) > 0:
            mueff_m = np.sum(neg) ** 2 / np.sum(neg ** 2)
            scale = min(1 + self.c1 / self.cmu, 1 + 2 * mueff_m / (me + 2),
                        (1 - self.c1 - self.cmu) / (d * self.cmu))
            wc[mu:] = scale * neg / np.sum(np.abs(neg))
        self.wc = wc
        self.chi = math.sqrt(d) * (1 - 1 / (4 * d) + 1 / (21 * d * d))
        self.mean = np.asarray(mean, dtype=float).copy()
        self.sigma = float(sigma)
        self.C = np.eye(d)
        self.pc = np.zeros(d)
        self.ps = np.zeros(d)
        self.gen = 0
        self.best_hist: list = []   # best f of each generation (for the tol_fun test)

    def _eig(self):
        vals, B = np.linalg.eigh(self.C)
        return B, np.sqrt(np.maximum(vals, 1e-300))

    def sample(self, rng):
        """Internal (unbounded) samples ``m + s B D z``, shape (lambda, d)."""
        B, D = self._eig()
        Z = rng.standard_normal((self.lam, self.d))
        return self.mean + self.sigma * (Z * D) @ B.T

    def update(self, Xint, f, cv, tol):
        """Update from the internal samples ``Xint`` and the values of their mirror images."""
        d = self.d
        order = deb_argsort(f, cv, tol)
        Yall = (Xint[order] - self.mean) / self.sigma
        Y = Yall[: len(self.w)]
        yw = self.w @ Y
        B, D = self._eig()
        self.mean = self.mean + self.sigma * yw
        invsqrt = (B / D) @ B.T
        self.ps = (1 - self.cs) * self.ps + math.sqrt(self.cs * (2 - self.cs) * self.mueff) * (
            invsqrt @ yw)
        self.gen += 1
        nps = float(np.linalg.norm(self.ps))
        hs = nps / math.sqrt(1 - (1 - self.cs) ** (2 * self.gen)) < (1.4 + 2 / (d + 1)) * self.chi
        self.pc = ((1 - self.cc) * self.pc
                   + hs * math.sqrt(self.cc * (2 - self.cc) * self.mueff) * yw)
        dh = (1 - hs) * self.cc * (2 - self.cc)
        wc = self.wc[: len(Yall)].copy()
        if self.active:  # negative weights act on steps rescaled to length sqrt(d) (eq. 46)
            norm2 = np.sum(((Yall @ B) / D) ** 2, axis=1)
            negm = wc < 0
            wc[negm] *= d / np.maximum(norm2[negm], 1e-300)
        self.C = ((1 + self.c1 * dh - self.c1 - self.cmu * np.sum(self.wc)) * self.C
                  + self.c1 * np.outer(self.pc, self.pc) + self.cmu * (Yall.T * wc) @ Yall)
        self.C = (self.C + self.C.T) / 2
        self.sigma *= math.exp(min(1.0, self.cs / self.ds * (nps / self.chi - 1)))
        self.sigma = min(self.sigma, 1e3)
        b = int(order[0])
        self.best_hist.append(float(f[b]) if cv[b] <= tol else math.inf)

    def stop(self, tol_x, tol_fun):
        if not np.all(np.isfinite(self.C)):
            return True
        B, D = self._eig()
        if self.sigma * D.max() < tol_x:
            return True
        if D.max() / D.min() > 1e7:  # cond(C) = (max/min)^2 > 1e14
            return True
        L = 10 + math.ceil(30 * self.d / self.lam)
        if len(self.best_hist) >= L:
            h = np.array(self.best_hist[-L:])
            if np.all(np.isfinite(h)) and h.max() - h.min() <= tol_fun * max(1.0, abs(h.min())):
                return True
        return False

    def state(self):
        return {"lam": self.lam, "active": self.active, "mean": self.mean.tolist(),
                "sigma": self.sigma,
                "C": self.C.tolist(), "pc": self.pc.tolist(), "ps": self.ps.tolist(),
                "gen": self.gen, "best_hist": list(self.best_hist)}

    @classmethod
    def from_state(cls, d, s):
        obj = cls(d, s["lam"], s["mean"], s["sigma"], s.get("active", True))
        obj.C = np.asarray(s["C"], dtype=float).reshape(d, d)
        obj.pc = np.asarray(s["pc"], dtype=float)
        obj.ps = np.asarray(s["ps"], dtype=float)
        obj.gen = int(s["gen"])
        obj.best_hist = [float(v) for v in s["best_hist"]]
        return obj


class GuidedEngine:
    """GFWA / LoT-FWA / CM-FWA generation logic on normalised points (see the module docstring).

    The owner (:class:`~washout.optimize.FireworksOptimizer`) asks :meth:`ask` for a batch,
    evaluates it, and passes the (possibly budget-truncated) values to :meth:`tell`, which
    returns ``True`` when a generation was completed.
    """

    def __init__(self, dim, method, options, x0u=None):
        self.d, self.method, self.o = dim, method, options
        self.core = method == "cmfwa"
        self.x0u = None if x0u is None else np.asarray(x0u, dtype=float)
        self.X = None                      # fireworks (n, d)
        self.f = self.cv = None            # their values (inf: not yet evaluated)
        self.A = np.full(options["n_fireworks"], options["amplitude_init"])
        self.phase = 0
        self.owner = None                  # firework index of each point of the last batch
        self.last = None                   # last explosion batch (U, f, cv) for guiding sparks
        self.cma = None
        self.core_int = None               # the core's last samples before mirroring
        self.restarts = 0
        self.local_restarts = 0
        self.run_start = 0                 # nfev when the core's current run began
        self.ipop_cost = 0                 # evaluations of the core's last non-local run
        self.ipop_lam = None               # its spark count
        self.local = False                 # the current core run is a local (end-phase) one
        self.inc = None                    # incumbent over all runs (u, f, cv)
        self.sweep = None                  # a coordinate sweep in progress (dict) or None
        self.swept_at = False              # the sweep at options["sweep_at"] of the budget
        self.run_cap = None                # nfev at which the current (exploration) run ends
        self.explore_runs = 0              # exploration runs started
        self.evals_per_gen = 1

    # ---------------------------------------------------------------- helpers
    def _core_lam(self):
        return self.o["popsize"] or 4 + int(3 * math.log(self.d))

    def _aux_sparks(self):
        n = self.o["n_fireworks"] - (1 if self.core else 0)
        if n <= 0:
            return 0
        m = self.o["n_sparks"]
        if m is None:  # CM-FWA: each auxiliary firework gets as many sparks as the core
            return self._core_lam()
        return max(2, m // self.o["n_fireworks"])

    def _guided(self):
        has_aux = self.o["n_fireworks"] > (1 if self.core else 0)
        return has_aux and int(self._aux_sparks() * self.o["sigma_guide"]) >= 1

    # ---------------------------------------------------------------- ask
    def ask(self, rng):
        n, d = self.o["n_fireworks"], self.d
        if self.X is None:
            U = rng.random((n, d))
            if self.x0u is not None:
                U[0] = self.x0u
            self.owner = np.arange(n)
            return U
        if self.phase == 1:
            return self._guiding_sparks()
        if self.sweep is not None:
            return self._sweep_points(rng)
        parts, owner = [], []
        k = self._aux_sparks()
        for i in range(n):
            if self.core and i == 0:
                self.core_int = self.cma.sample(rng)
                S = linquad(self.core_int) if self.o["boundary"] == "linquad" else mirror(
                    self.core_int)
            else:
                S = self.X[i] + self.A[i] * rng.uniform(-1.0, 1.0, (k, d))
                out = (S < 0.0) | (S > 1.0)
                S[out] = rng.random(int(out.sum()))
                if not np.isfinite(self.f[i]) and np.isinf(self.cv[i]):  # restarted: evaluate it
                    S = np.vstack([self.X[i], S])
            parts.append(S)
            owner.append(np.full(len(S), i))
        self.owner = np.concatenate(owner)
        U = np.concatenate(parts, axis=0)
        self.evals_per_gen = len(U) + (n - (1 if self.core else 0))
        return U

    def _sweep_fits(self, nfev, budget):
        """Whether a whole sweep (``d * options["sweep"]`` points) fits in the budget left."""
        return budget - nfev >= self.d * self.o["sweep"]

    def _begin_sweep(self, lam, mean, sigma, explore=False, keep=False):
        """Sweep around the core's best point, then start the core run ``(lam, mean, sigma)``
        (``lam`` None: go on with the current run; ``explore``: an exploration run, capped)
        unless the sweep finds a better point (``keep``: even then)."""
        self.sweep = {"lam": lam, "sigma": sigma,
                      "mean": None if mean is None else np.asarray(mean).tolist(),
                      "round": 0, "improved": False,
                      "base": [self.X[0].tolist(), float(self.f[0]), float(self.cv[0])]}
        if explore:  # only then: a sweep without exploration has the keys it always had
            self.sweep["explore"] = True
            self.sweep["keep"] = bool(keep)

    def _sweep_points(self, rng):
        """The sweep's base point with one coordinate at a time moved to ``k`` stratified
        random values of its whole range (``k = options["sweep"]``): ``d * k`` points."""
        k, d = self.o["sweep"], self.d
        vals = (np.arange(k)[None, :] + rng.random((d, k))) / k       # (d, k) stratified
        U = np.repeat(np.asarray(self.sweep["base"][0])[None, :], d * k, axis=0)
        U[np.arange(d * k), np.repeat(np.arange(d), k)] = vals.reshape(-1)
        self.owner = np.full(d * k, -1)
        return U

    def _sweep_told(self, U, f, cv, rng, nfev, budget):
        """Absorb a sweep: sweep again from an improved base (``sweep_rounds`` sweeps at most);
        then start the core at the improved base with the default spark count and the step
        ``sweep_sigma``, or, if nothing improved, the planned run (or go on with the current)."""
        tol, o, sw = self.o["feasibility_tol"], self.o, self.sweep
        j = int(deb_argsort(f, cv, tol)[0])
        base = sw["base"]
        better = bool(deb_better(f[j], cv[j], base[1], base[2], tol))
        if better:
            sw["base"] = [U[j].tolist(), float(f[j]), float(cv[j])]
            sw["improved"] = True
            if bool(deb_better(f[j], cv[j], self.inc[1], self.inc[2], tol)):
                self.inc = (U[j].copy(), float(f[j]), float(cv[j]))
        sw["round"] += 1
        if better and sw["round"] < o["sweep_rounds"] and self._sweep_fits(nfev, budget):
            return
        self.sweep = None
        if sw["lam"] is None and not sw["improved"]:
            return  # a scheduled sweep found nothing: the core's run goes on
        lam, sigma = sw["lam"], sw["sigma"]
        mean = None if sw["mean"] is None else np.asarray(sw["mean"], dtype=float)
        explore = bool(sw.get("explore", False))
        if sw["improved"] and not sw.get("keep", False):
            # a better basin along one coordinate: refine it with the default spark count;
            # bookkept like an end-phase run (IPOP's growth goes on from the last IPOP run),
            # capped like the exploration run it replaces. After an exploration run
            # (``keep``) the improved point is only kept in the incumbent (the end phase
            # refines it) and the next exploration run goes on as planned
            lam = self._core_lam()
            sigma = o["local_sigma"] if o["sweep_sigma"] is None else o["sweep_sigma"]
            b = np.asarray(sw["base"][0], dtype=float)
            mean = linquad_inverse(b) if o["boundary"] == "linquad" else b
            self.local = True
        self._start_core(lam, mean, sigma)
        self.run_cap = nfev + o["explore"] if explore else None

    def _start_core(self, lam, mean, sigma):
        self.cma = _CMA(self.d, lam, mean, sigma, self.o["active"])
        self.X[0], self.f[0], self.cv[0] = np.clip(mean, 0.0, 1.0), np.inf, np.inf

    def _guiding_sparks(self):
        U, f, cv = self.last
        tol = self.o["feasibility_tol"]
        G, owner = [], []
        for i in range(1 if self.core else 0, self.o["n_fireworks"]):
            idx = np.flatnonzero(self.owner_last == i)
            top = int(len(idx) * self.o["sigma_guide"])
            if top < 1:
                continue
            order = idx[deb_argsort(f[idx], cv[idx], tol)]
            delta = U[order[:top]].mean(axis=0) - U[order[-top:]].mean(axis=0)
            G.append(np.clip(self.X[i] + delta, 0.0, 1.0))
            owner.append(i)
        self.owner = np.array(owner, dtype=int)
        return np.array(G).reshape(-1, self.d)

    # ---------------------------------------------------------------- tell
    def tell(self, U, f, cv, rng, nfev, budget):
        """Take the values of the last batch (``len(U)`` may be truncated); True if a
        generation ended."""
        tol = self.o["feasibility_tol"]
        owner = self.owner[: len(U)]
        if self.sweep is not None:
            self._sweep_told(U, f, cv, rng, nfev, budget)
            return True
        if self.X is None:
            n = self.o["n_fireworks"]
            X = rng.random((n, self.d)) if len(U) < n else U.copy()
            X[: len(U)] = U
            fx = np.full(n, np.inf)
            cx = np.full(n, np.inf)
            fx[: len(U)], cx[: len(U)] = f, cv
            self.X, self.f, self.cv = X, fx, cx
            if self.core:
                self.cma = _CMA(self.d, self._core_lam(), self.X[0], self.o["sigma0"],
                                self.o["active"])
            return False
        if self.phase == 0:
            if self.core:
                sel = owner == 0
                if sel.sum() == self.cma.lam:
                    self.cma.update(self.core_int, f[sel], cv[sel], tol)
            if self._guided():
                self.last = (U, f, cv)
                self.owner_last = owner
                self.phase = 1
                self.f_old, self.cv_old = self.f.copy(), self.cv.copy()
                self._absorb(U, f, cv, owner)
                return False
            self.f_old, self.cv_old = self.f.copy(), self.cv.copy()
            self._absorb(U, f, cv, owner)
        else:
            self._absorb(U, f, cv, owner)
            self.phase = 0
        self._end_generation(rng, nfev, budget)
        return True

    def _absorb(self, U, f, cv, owner):
        """Each firework keeps the best of itself and its new points (Deb's rules)."""
        tol = self.o["feasibility_tol"]
        j = int(deb_argsort(f, cv, tol)[0])
        if self.inc is None or bool(deb_better(f[j], cv[j], self.inc[1], self.inc[2], tol)):
            self.inc = (U[j].copy(), float(f[j]), float(cv[j]))
        for i in np.unique(owner):
            idx = np.flatnonzero(owner == i)
            j = idx[deb_argsort(f[idx], cv[idx], tol)[0]]
            if bool(deb_better(f[j], cv[j], self.f[i], self.cv[i], tol)):
                self.X[i], self.f[i], self.cv[i] = U[j], f[j], cv[j]

    def _end_generation(self, rng, nfev, budget):
        o, tol = self.o, self.o["feasibility_tol"]
        n = o["n_fireworks"]
        first_aux = 1 if self.core else 0
        improved = deb_better(self.f, self.cv, self.f_old, self.cv_old, tol)
        for i in range(first_aux, n):
            self.A[i] *= o["c_a"] if improved[i] else o["c_r"]
        # loser-out tournament (Li & Tan 2018): I_i > 0 and F_i - I_i (T_max - t) > F_best
        if n > 1:
            F = deb_fitness(np.concatenate([self.f_old, self.f]),
                            np.concatenate([self.cv_old, self.cv]), tol)
            F_old, F_new = F[:n], F[n:]
            best = int(deb_argsort(self.f, self.cv, tol)[0])
            gens_left = max(budget - nfev, 0) / max(self.evals_per_gen, 1)
            for i in range(first_aux, n):
                I = F_old[i] - F_new[i]
                if i != best and I > 0 and F_new[i] - I * gens_left > F_new[best]:
                    self.X[i] = rng.random(self.d)
                    self.f[i], self.cv[i] = np.inf, np.inf
                    self.A[i] = o["amplitude_init"]
        if (self.core and o["sweep"] and o["sweep_at"] is not None and not self.swept_at
                and nfev >= o["sweep_at"] * budget and self._sweep_fits(nfev, budget)):
            # once, at a fraction of the budget: a sweep around the core's best; its run goes
            # on unchanged unless the sweep finds a better point
            self.swept_at = True
            self._begin_sweep(None, None, None)
            return
        capped = self.run_cap is not None and nfev >= self.run_cap
        if self.core and o["restarts"] and (capped or self.cma.stop(o["tol_x"], o["tol_fun"])):
            was_capped = self.run_cap is not None   # an exploration run (or its stand-in)
            self.run_cap = None
            self.restarts += 1
            if not self.local:
                self.ipop_cost, self.ipop_lam = nfev - self.run_start, self.cma.lam
            self.run_start = nfev
            growth = o["popsize_growth"]
            self.local = bool(o["end_phase"] and self.inc is not None
                              and budget - nfev < self.ipop_cost * growth)
            if self.local:
                # the budget left is less than the next IPOP run (a larger population from a
                # random point) is expected to take: refine around the incumbent instead,
                # with the default spark count and a small step
                self.local_restarts += 1
                lam, sigma = self._core_lam(), o["local_sigma"]
                mean = (linquad_inverse(self.inc[0]) if o["boundary"] == "linquad"
                        else self.inc[0].copy())
            elif o["explore"]:
                # exploration instead of IPOP: a short run from a uniform random point with
                # the default spark count and the step explore_sigma (default sigma0),
                # capped at o["explore"] evaluations; the best basin found is kept in the
                # incumbent, which the end phase refines
                self.explore_runs += 1
                lam, mean = self._core_lam(), rng.random(self.d)
                sigma = o["sigma0"] if o["explore_sigma"] is None else o["explore_sigma"]
            else:
                lam = int(round(self.ipop_lam * growth))
                sigma = o["sigma0"] if o["restart_sigma"] is None else o["restart_sigma"]
                if o["restart_mean"] == "incumbent" and self.inc is not None:
                    mean = (linquad_inverse(self.inc[0]) if o["boundary"] == "linquad"
                            else self.inc[0].copy())
                else:
                    mean = rng.random(self.d)
            explore = bool(o["explore"]) and not self.local
            if o["sweep"] and self._sweep_fits(nfev, budget):
                # sweeps first, then this run
                self._begin_sweep(lam, mean, sigma, explore, keep=was_capped)
            else:
                self._start_core(lam, mean, sigma)
                if explore:
                    self.run_cap = nfev + o["explore"]

    # ---------------------------------------------------------------- state
    def state(self):
        def arr(a):
            return None if a is None else np.asarray(a).tolist()
        return {"X": arr(self.X), "f": arr(self.f), "cv": arr(self.cv), "A": arr(self.A),
                "phase": self.phase, "owner": arr(self.owner),
                "owner_last": arr(getattr(self, "owner_last", None)),
                "last": None if self.last is None else [arr(a) for a in self.last],
                "f_old": arr(getattr(self, "f_old", None)),
                "cv_old": arr(getattr(self, "cv_old", None)),
                "cma": None if self.cma is None else self.cma.state(),
                "core_int": arr(self.core_int),
                "restarts": self.restarts, "evals_per_gen": self.evals_per_gen,
                "local_restarts": self.local_restarts, "run_start": self.run_start,
                "ipop_cost": self.ipop_cost, "ipop_lam": self.ipop_lam, "local": self.local,
                "inc": None if self.inc is None else [arr(self.inc[0]), self.inc[1],
                                                      self.inc[2]],
                "sweep": self.sweep, "swept_at": self.swept_at, "run_cap": self.run_cap,
                "explore_runs": self.explore_runs}

    def load(self, s):
        d = self.d

        def arr(a, dtype=float, shape=None):
            if a is None:
                return None
            a = np.asarray(a, dtype=dtype)
            return a.reshape(shape) if shape is not None else a
        self.X = arr(s["X"], shape=(-1, d))
        self.f, self.cv, self.A = arr(s["f"]), arr(s["cv"]), arr(s["A"])
        self.phase = int(s["phase"])
        self.owner = arr(s["owner"], int)
        if s["owner_last"] is not None:
            self.owner_last = arr(s["owner_last"], int)
        if s["last"] is not None:
            U, f, cv = s["last"]
            self.last = (arr(U, shape=(-1, d)), arr(f), arr(cv))
        if s["f_old"] is not None:
            self.f_old, self.cv_old = arr(s["f_old"]), arr(s["cv_old"])
        self.cma = None if s["cma"] is None else _CMA.from_state(d, s["cma"])
        self.core_int = arr(s.get("core_int"), shape=(-1, d))
        self.restarts = int(s["restarts"])
        self.evals_per_gen = int(s["evals_per_gen"])
        self.local_restarts = int(s.get("local_restarts", 0))
        self.run_start, self.ipop_cost = int(s.get("run_start", 0)), int(s.get("ipop_cost", 0))
        lam = s.get("ipop_lam")
        self.ipop_lam = None if lam is None else int(lam)
        self.local = bool(s.get("local", False))
        inc = s.get("inc")
        self.inc = None if inc is None else (arr(inc[0]), float(inc[1]), float(inc[2]))
        self.sweep = s.get("sweep")
        self.swept_at = bool(s.get("swept_at", False))
        cap = s.get("run_cap")
        self.run_cap = None if cap is None else int(cap)
        self.explore_runs = int(s.get("explore_runs", 0))
