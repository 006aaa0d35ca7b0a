"""Hurwitz stability of the washout filters (paper, Section 4.2, eqs. 12-15).

Every channel of the cueing algorithm is a linear filter whose characteristic polynomial (the
denominator of its transfer function) must be Hurwitz: all roots in the open left half-plane.
This module gives

- :func:`routh_hurwitz`, the Routh-Hurwitz test of any real polynomial, with named conditions
  (the explicit ones for degree <= 3, the Routh first column above that) and the Routh table;
- :func:`hurwitz_margins`, the same conditions as continuous, dimensionless constraint values
  ``g <= 0`` for an optimizer;
- the characteristic polynomial of each channel (:func:`translational_polynomial`,
  :func:`tilt_polynomial`, :func:`rotational_polynomial`);
- :func:`check_params`, :func:`constraint_values` and :func:`require_stable` for a whole
  :class:`~washout.params.WashoutParams`.

The paper's conditions, and where this module differs
------------------------------------------------------
The translational high-pass of third order, ``s^3 / ((s^2 + 2 zeta w1 s + w1^2)(s + w2))``, has
the characteristic polynomial (paper eq. 12, which is right)::

    s^3 + (2 zeta w1 + w2) s^2 + (w1^2 + 2 zeta w1 w2) s + w1^2 w2
        = s^3 + a2 s^2 + a1 s + a0

whose Hurwitz conditions are ``a2 > 0, a1 > 0, a0 > 0, a2*a1 - a0 > 0``. The paper's eq. (13)
lists instead ``2 zeta w1 + w2 > 0``, ``w1 + 2 zeta w2 > 0`` and
``w1^2 + 2 zeta w1 w2 + w2^2 > 0``. Those are ``a2 > 0``, ``a1 / w1 > 0`` and
``(a2*a1 - a0) / (2 zeta w1) > 0`` (indeed ``a2*a1 - a0 = 2 zeta w1 (w1^2 + 2 zeta w1 w2 +
w2^2)``): they equal the Hurwitz conditions only when one already knows ``w1 > 0``,
``zeta > 0`` and ``w2 > 0``, and they omit ``a0 = w1^2 w2 > 0`` altogether, so a negative
``w2`` (a right-half-plane pole) passes them. This module implements the Hurwitz conditions
themselves. The tilt (eq. 14: ``zeta w > 0, w^2 > 0``, i.e. for the monic quadratic
``a1 > 0, a0 > 0``) and first-order rotational (eq. 15: ``w > 0``) conditions are the paper's.

Note ``w^2 > 0`` holds for any nonzero w: a quadratic ``s^2 + 2 zeta w s + w^2`` is Hurwitz iff
``zeta w > 0`` and ``w != 0``, so a negative ``omega_n`` with a negative ``zeta`` is stable (it is
the same filter as the positive pair).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from washout._validate import number
from washout.errors import ParameterError, UnstableParametersError

#: Relative tolerance below which a computed Routh entry (or the cubic's ``a2*a1 - a0``) counts
#: as an exact zero, relative to the magnitude of the terms it was computed from.
RTOL = 1e-12


# -- polynomials ----------------------------------------------------------------------------

def _normalise(coeffs) -> np.ndarray:
    """Real coefficients, highest power first: leading zeros stripped, made monic."""
    if np.iscomplexobj(coeffs):
        raise ParameterError("polynomial: expected real coefficients, got complex ones")
    try:
        a = np.asarray(coeffs, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"polynomial: expected a sequence of numbers, got {coeffs!r}"
        ) from None
    if a.ndim != 1 or a.size == 0:
        raise ParameterError(
            f"polynomial: expected a 1-d sequence of coefficients, got shape {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"polynomial: expected finite coefficients, got {a.tolist()}")
    nz = np.flatnonzero(a)
    if nz.size == 0:
        raise ParameterError("polynomial: all coefficients are zero (no characteristic equation)")
    a = a[nz[0]:]
    return a / a[0]  # monic; a negative leading coefficient flips every sign


def format_polynomial(coeffs, var: str = "s", digits: int = 6) -> str:
    """``[1, 5, 6.25]`` -> ``"s^2 + 5 s + 6.25"`` (highest power first; zero terms omitted)."""
    a = np.asarray(coeffs, dtype=float)
    n = a.size - 1
    terms: list[str] = []
    for k, c in enumerate(a):
        p = n - k
        if c == 0 and not (p == 0 and not terms):
            continue
        mag = abs(c)
        num = f"{mag:.{digits}g}"
        if p == 0:
            body = num
        else:
            power = var if p == 1 else f"{var}^{p}"
            body = power if mag == 1 else f"{num} {power}"
        if not terms:
            terms.append(("-" if c < 0 else "") + body)
        else:
            terms.append(("- " if c < 0 else "+ ") + body)
    return " ".join(terms) if terms else "0"


@dataclass(frozen=True)
class Condition:
    """One named stability condition ``name`` (e.g. ``"a2*a1 - a0 > 0"``) and its value."""

    name: str
    value: float
    ok: bool

    def to_dict(self) -> dict:
        return {"name": self.name, "value": float(self.value), "ok": bool(self.ok)}


@dataclass(frozen=True)
class HurwitzResult:
    """Outcome of :func:`routh_hurwitz`.

    Attributes
    ----------
    coeffs
        The polynomial as tested: leading zeros stripped, divided by its leading coefficient.
    stable
        True iff every root has a negative real part (asymptotic stability).
    conditions
        The named conditions: for degree 1-3 the explicit ones of the monic polynomial
        (``a0 > 0``; ``a1 > 0, a0 > 0``; ``a2 > 0, a1 > 0, a0 > 0, a2*a1 - a0 > 0``), for degree
        >= 4 the Routh first column ``routh s^k > 0``, k = n-1 .. 0. Degree 0 has none (a nonzero
        constant has no roots and counts as stable).
    table
        The Routh table, shape ``(n + 1, n // 2 + 1)``, with the values actually used (a zero
        first entry replaced by a small epsilon, a zero row by the derivative of the auxiliary
        polynomial).
    first_column
        ``table[:, 0]`` as computed, before those replacements (so a degenerate entry reads 0).
    degenerate
        Notes on every replacement made (empty when the table was regular).
    sign_changes
        Sign changes down the first column of ``table``: the number of roots in the open right
        half-plane (with a zero row, roots on the imaginary axis are not counted).
    """

    coeffs: np.ndarray
    stable: bool
    conditions: list[Condition]
    table: np.ndarray
    first_column: np.ndarray
    degenerate: list[str] = field(default_factory=list)
    sign_changes: int = 0

    @property
    def failing(self) -> list[str]:
        """Names of the conditions that do not hold."""
        return [c.name for c in self.conditions if not c.ok]

    @property
    def degree(self) -> int:
        return self.coeffs.size - 1


def _balance(a: np.ndarray) -> float:
    """``rho = max_k |a_k|^(1/k)`` of monic ``a`` (1 if that is 0): ``s = rho s'`` makes every
    coefficient of the monic polynomial in ``s'`` at most 1 in size, one of them exactly 1."""
    n = a.size - 1
    if n == 0:
        return 1.0
    with np.errstate(over="ignore"):
        rho = float(np.max(np.abs(a[1:]) ** (1.0 / np.arange(1, n + 1))))
    return rho if rho > 0 and math.isfinite(rho) else 1.0


def _rescale(x: np.ndarray, rho: float, power) -> np.ndarray:
    """``x * rho**power`` elementwise, through logarithms so that neither factor overflows or
    underflows on its own (0 stays 0; a product out of range becomes inf or 0)."""
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        out = np.sign(x) * np.exp(np.log(np.abs(x)) + np.asarray(power) * math.log(rho))
    return np.where(x == 0, 0.0, np.where(np.isnan(x), x, out))


def routh_table(a: np.ndarray, *, rtol: float = RTOL) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The Routh table of the monic real coefficients ``a`` (see :class:`HurwitzResult`).

    Returns ``(table, first_column, notes)``. The table is computed for the balanced polynomial
    (variable rescaled as in :func:`hurwitz_margins`, which scales the entry in row ``k``,
    column ``j`` by ``rho^-(k + 2j)`` and leaves every sign alone) and scaled back. On the
    balanced scale a coefficient of size <= ``rtol``, and a computed entry within ``rtol`` of
    the terms it came from, count as 0. A zero first entry in a row that is not all zero is
    replaced by ``1e-9`` times the row scale (epsilon method); a zero row ``s^m`` (m >= 1) by
    the coefficients of the derivative of the auxiliary polynomial built from row ``s^(m+1)``.
    Either way the polynomial has roots on or to the right of the imaginary axis (or, for a
    negligible coefficient, roots small against ``rho``: m roots of size ``r rho`` make a
    coefficient of size about ``r^m``, so two stable roots at ``1e-6 rho`` are taken as
    marginal; conservative, never the other way). After several replacements the later
    entries can overflow to inf or nan; they no longer matter then.
    """
    n = a.size - 1
    rho = _balance(a)
    b = _rescale(a, rho, -np.arange(n + 1))
    notes: list[str] = []
    small = (np.abs(b) <= rtol) & (b != 0)
    if np.any(small):
        b = np.where(small, 0.0, b)
        notes.append("negligible coefficient(s) of " + ", ".join(
            f"s^{n - k}" for k in np.flatnonzero(small)) + " taken as 0")
    width = n // 2 + 1
    t = np.zeros((n + 1, width))
    t[0, : b[0::2].size] = b[0::2]
    if n >= 1:
        t[1, : b[1::2].size] = b[1::2]
    first = np.zeros(n + 1)
    first[0] = t[0, 0]
    extra = np.zeros(n + 1)  # row k of the table = balanced row k * rho^(k + 2j + extra[k])
    for k in range(1, n + 1):
        if k >= 2:
            extra[k] = extra[k - 2]  # each computed row is linear in the row two above
            r0, r1 = t[k - 2], t[k - 1]
            p = r1[0]
            for j in range(width - 1):
                term = r0[0] * r1[j + 1] / p
                val = r0[j + 1] - term
                tol = rtol * (abs(r0[j + 1]) + abs(term))
                t[k, j] = 0.0 if abs(val) <= tol else val
        first[k] = t[k, 0]
        m = n - k  # the power of s this row stands for
        if t[k, 0] != 0.0 or m == 0:
            if t[k, 0] == 0.0:
                notes.append("zero entry in row s^0")
            continue
        if not np.any(t[k]):
            deg = m + 1
            aux = t[k - 1]
            for j in range(width):
                t[k, j] = aux[j] * (deg - 2 * j) if deg - 2 * j > 0 else 0.0
            extra[k] = extra[k - 1] - 1  # d/ds' = rho d/ds
            notes.append(
                f"zero row s^{m}: replaced by the derivative of the auxiliary polynomial of "
                f"row s^{deg} (roots symmetric about the origin)"
            )
        else:
            scale = max(float(np.max(np.abs(t[k]))), float(np.max(np.abs(t[k - 1]))))
            t[k, 0] = 1e-9 * scale
            notes.append(f"zero first entry in row s^{m}: replaced by epsilon")
    weight = np.arange(n + 1)[:, None] + 2 * np.arange(width)[None, :]
    weight = weight + extra[:, None]
    return _rescale(t, rho, weight), _rescale(first, rho, np.arange(n + 1) + extra), notes


def routh_hurwitz(coeffs, *, rtol: float = RTOL) -> HurwitzResult:
    """Routh-Hurwitz test of a real polynomial (coefficients highest power first).

    Parameters
    ----------
    coeffs
        Real, finite coefficients. Leading zeros are stripped; a negative leading coefficient is
        normalised away (the polynomial is divided by its leading coefficient).
    rtol
        Relative tolerance for calling a computed entry zero (see :func:`routh_table`).

    Returns
    -------
    HurwitzResult
        ``stable`` is True iff every root has a negative real part. A zero anywhere in the
        first column (including a root at s = 0) means not asymptotically stable.

    Raises
    ------
    ParameterError
        All coefficients zero, non-finite, complex or not a 1-d sequence.

    Examples
    --------
    >>> r = routh_hurwitz([1, 5.5, 8.75, 3.125])      # (s^2 + 5 s + 6.25)(s + 0.5)
    >>> r.stable, [c.name for c in r.conditions]
    (True, ['a2 > 0', 'a1 > 0', 'a0 > 0', 'a2*a1 - a0 > 0'])
    >>> routh_hurwitz([1, -1, 2]).failing
    ['a1 > 0']
    """
    a = _normalise(coeffs)
    n = a.size - 1
    with np.errstate(over="ignore", invalid="ignore"):  # repeated epsilons can overflow
        table, first, notes = routh_table(a, rtol=rtol)
    conds: list[Condition] = []
    if n == 1:
        conds = [Condition("a0 > 0", a[1], a[1] > 0)]
    elif n == 2:
        conds = [Condition("a1 > 0", a[1], a[1] > 0), Condition("a0 > 0", a[2], a[2] > 0)]
    elif n == 3:
        a2, a1, a0 = a[1], a[2], a[3]
        d = a2 * a1 - a0
        conds = [
            Condition("a2 > 0", a2, a2 > 0),
            Condition("a1 > 0", a1, a1 > 0),
            Condition("a0 > 0", a0, a0 > 0),
            Condition("a2*a1 - a0 > 0", d, d > rtol * (abs(a2 * a1) + abs(a0))),
        ]
    elif n >= 4:
        conds = [Condition(f"routh s^{n - k} > 0", first[k], first[k] > 0)
                 for k in range(1, n + 1)]
    col = table[:, 0]
    signs = np.sign(col[np.isfinite(col) & (col != 0)])
    changes = int(np.count_nonzero(signs[1:] != signs[:-1]))
    return HurwitzResult(
        coeffs=a,
        stable=all(c.ok for c in conds),
        conditions=[Condition(c.name, float(c.value), bool(c.ok)) for c in conds],
        table=table,
        first_column=first,
        degenerate=notes,
        sign_changes=changes,
    )


def _hurwitz_matrix(b: np.ndarray) -> np.ndarray:
    """Hurwitz matrix of monic ``b`` (b[0] = 1): ``H[i, j] = b[2 (j+1) - (i+1)]`` (1-indexed)."""
    n = b.size - 1
    h = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            k = 2 * (j + 1) - (i + 1)
            if 0 <= k <= n:
                h[i, j] = b[k]
    return h


def hurwitz_margins(coeffs) -> np.ndarray:
    """Stability constraints as values ``g`` that are negative iff the condition holds.

    The polynomial is made monic and its variable rescaled, ``s = rho s'`` with
    ``rho = max_k |a_k|^(1/k)`` (a root-size bound; 1 if all lower coefficients are 0), so that
    every coefficient lies in [-1, 1] and the values are dimensionless and unchanged by a change
    of time unit (``p(s)`` and ``c^n p(s / c)`` give the same margins). With ``b_k = a_k /
    rho^k`` (monic ``s^n + b_1 s^(n-1) + ... + b_n``):

    - degree 1: ``[-b1]``; degree 2: ``[-b1, -b2]``;
    - degree 3 (``s^3 + a2 s^2 + a1 s + a0``): ``-[a2, a1, a0, a2*a1 - a0]`` in scaled form;
    - degree n >= 4: ``-[D_1, ..., D_{n-1}, b_n]`` with ``D_k`` the leading principal minors of
      the Hurwitz matrix (polynomials in the coefficients, so smooth, unlike Routh entries).

    The polynomial is Hurwitz iff every value is < 0; a value of exactly 0 is the stability
    boundary (a root on the imaginary axis), so an optimizer that accepts ``g <= 0`` should ask
    for a small margin (e.g. ``g <= -1e-3``) if it must stay strictly stable. A positive value
    is the size of the violation. Degree 0 gives an empty array.
    """
    if isinstance(coeffs, np.ndarray) and coeffs.dtype == np.float64 and 2 <= coeffs.size <= 4:
        vals = _small_margins(coeffs.tolist())  # every channel of the classical families
        if vals is not None:  # (None: a zero or non-finite coefficient, checked below)
            return 0.0 - np.array(vals)
    a = _normalise(coeffs)
    n = a.size - 1
    if n == 0:
        return np.empty(0)
    if n <= 3:
        vals = _small_margins(a.tolist())
    else:
        b = _rescale(a, _balance(a), -np.arange(n + 1))
        h = _hurwitz_matrix(b)
        with np.errstate(divide="ignore", invalid="ignore"):
            vals = [np.linalg.det(h[:m, :m]) for m in range(1, n)] + [b[n]]
    return 0.0 - np.asarray(vals, dtype=float)  # 0.0 - x: no negative zeros


def _small_margins(c: list) -> list | None:
    """:func:`hurwitz_margins`' values (before the sign) of degree 1-3, over Python floats (the
    balancing of :func:`_balance` and the logarithmic rescaling of :func:`_rescale`, at a
    tenth of numpy's cost on a few numbers). None for a zero leading coefficient or a
    non-finite one (:func:`_normalise` then names the problem or strips the zeros)."""
    if c[0] == 0.0 or not all(math.isfinite(x) for x in c):
        return None
    a = [x / c[0] for x in c]
    n = len(a) - 1
    rho = max(abs(a[k]) ** (1.0 / k) for k in range(1, n + 1))
    rho = rho if rho > 0 and math.isfinite(rho) else 1.0
    lr = math.log(rho)
    # |a_k| <= rho^k by the choice of rho, so no b_k overflows (an underflow is 0)
    b = [math.copysign(math.exp(math.log(abs(x)) - k * lr), x) if x != 0.0 else 0.0
         for k, x in enumerate(a)]
    if n == 1:
        return [b[1]]
    if n == 2:
        return [b[1], b[2]]
    return [b[1], b[2], b[3], b[1] * b[2] - b[3]]


# -- channel polynomials ---------------------------------------------------------------------


def translational_polynomial(omega_n: float, zeta: float, omega_b: float = 0.0,
                             order: int = 3) -> np.ndarray:
    """Characteristic polynomial of the translational high-pass (paper eqs. 1 and 12).

    Order 3 with ``omega_b != 0``: ``(s^2 + 2 zeta w1 s + w1^2)(s + w2)`` =
    ``s^3 + (2 zeta w1 + w2) s^2 + (w1^2 + 2 zeta w1 w2) s + w1^2 w2`` with ``w1 = omega_n``,
    ``w2 = omega_b``. Order 2, or order 3 with ``omega_b == 0`` exactly (the extra pole and zero
    cancel): ``s^2 + 2 zeta w1 s + w1^2``. See the module docstring for the paper's eq. (13).
    """
    w1 = number(omega_n, "omega_n")
    z = number(zeta, "zeta")
    w2 = number(omega_b, "omega_b")
    if order not in (2, 3):
        raise ParameterError(f"translational order: expected 2 or 3, got {order!r}")
    if order == 2 or w2 == 0.0:
        return np.array([1.0, 2 * z * w1, w1 * w1])
    return np.array([1.0, 2 * z * w1 + w2, w1 * w1 + 2 * z * w1 * w2, w1 * w1 * w2])


def tilt_polynomial(omega_n: float, zeta: float) -> np.ndarray:
    """Characteristic polynomial of the tilt low-pass (paper eqs. 3 and 14):
    ``s^2 + 2 zeta w s + w^2``."""
    w = number(omega_n, "omega_n")
    z = number(zeta, "zeta")
    return np.array([1.0, 2 * z * w, w * w])


def rotational_polynomial(omega_n: float, zeta: float = 1.0, order: int = 1) -> np.ndarray:
    """Characteristic polynomial of the rotational high-pass: ``s + w`` for order 1 (paper
    eqs. 2 and 15, w is the paper's omega_b), ``s^2 + 2 zeta w s + w^2`` for order 2."""
    w = number(omega_n, "omega_n")
    z = number(zeta, "zeta")
    if order == 1:
        return np.array([1.0, w])
    if order == 2:
        return np.array([1.0, 2 * z * w, w * w])
    raise ParameterError(f"rotational order: expected 1 or 2, got {order!r}")


#: Constraint names of the paper (Section 4.2) -> channel group.
CONSTRAINT_GROUPS = {"S.t.1": "translational", "S.t.2": "tilt", "S.t.3": "rotational"}


def channel_polynomials(params) -> dict[str, tuple[str, np.ndarray]]:
    """``{channel name: (group, coefficients)}`` of a :class:`~washout.params.WashoutParams`.

    Channels: ``translational.x/y/z``, ``tilt.x`` (-> pitch), ``tilt.y`` (-> roll) (absent when
    tilt coordination is disabled), ``rotational.roll/pitch/yaw``. A family other than the
    classical (``params.family``) adds its own channels, and keeps the classical ones only when
    it builds on them (``uses_classical``).
    """
    fam = getattr(params, "family", None)
    if fam is not None:
        extra = dict(fam.channel_polynomials(params))
        if not fam.uses_classical:
            return extra
        return {**_classical_polynomials(params), **extra}
    return _classical_polynomials(params)


def _classical_polynomials(params) -> dict[str, tuple[str, np.ndarray]]:
    tr, ti, ro = params.translational, params.tilt, params.rotational
    out: dict[str, tuple[str, np.ndarray]] = {}
    for i, ax in enumerate("xyz"):
        out[f"translational.{ax}"] = (
            "translational",
            translational_polynomial(tr.omega_n[i], tr.zeta[i], tr.omega_b[i], tr.order),
        )
    if ti.enabled:
        for i, ax in enumerate("xy"):
            out[f"tilt.{ax}"] = ("tilt", tilt_polynomial(ti.omega_n[i], ti.zeta[i]))
    for i, ax in enumerate(("roll", "pitch", "yaw")):
        out[f"rotational.{ax}"] = (
            "rotational", rotational_polynomial(ro.omega_n[i], ro.zeta[i], ro.order)
        )
    return out


_DESCRIPTIONS = {
    "translational.x": "translational high-pass, x (surge)",
    "translational.y": "translational high-pass, y (sway)",
    "translational.z": "translational high-pass, z (heave)",
    "tilt.x": "tilt low-pass, x -> pitch",
    "tilt.y": "tilt low-pass, y -> roll",
    "rotational.roll": "rotational high-pass, roll",
    "rotational.pitch": "rotational high-pass, pitch",
    "rotational.yaw": "rotational high-pass, yaw",
}


@dataclass(frozen=True)
class ChannelStability:
    """Stability of one filter channel."""

    name: str
    group: str
    coeffs: np.ndarray
    roots: np.ndarray
    stable: bool
    failing: tuple[str, ...]
    conditions: tuple[Condition, ...]

    @property
    def polynomial(self) -> str:
        return format_polynomial(self.coeffs)

    @property
    def description(self) -> str:
        return _DESCRIPTIONS.get(self.name, self.name)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "group": self.group,
            "description": self.description,
            "polynomial": self.polynomial,
            "coeffs": [float(c) for c in self.coeffs],
            "roots": [[float(r.real), float(r.imag)] for r in self.roots],
            "stable": bool(self.stable),
            "failing": list(self.failing),
            "conditions": [c.to_dict() for c in self.conditions],
        }


@dataclass(frozen=True)
class StabilityReport:
    """Stability of every channel of one parameter set (:func:`check_params`)."""

    name: str
    channels: tuple[ChannelStability, ...]

    @property
    def stable(self) -> bool:
        return all(c.stable for c in self.channels)

    @property
    def unstable(self) -> list[ChannelStability]:
        return [c for c in self.channels if not c.stable]

    def channel(self, name: str) -> ChannelStability:
        for c in self.channels:
            if c.name == name:
                return c
        raise KeyError(f"no channel {name!r} (have: {', '.join(c.name for c in self.channels)})")

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "stable": self.stable,
            "unstable": [c.name for c in self.unstable],
            "channels": [c.to_dict() for c in self.channels],
        }


def check_params(params) -> StabilityReport:
    """Routh-Hurwitz test of every channel of a :class:`~washout.params.WashoutParams`."""
    channels = []
    for name, (group, coeffs) in channel_polynomials(params).items():
        r = routh_hurwitz(coeffs)
        channels.append(ChannelStability(
            name=name, group=group, coeffs=r.coeffs, roots=np.roots(r.coeffs),
            stable=r.stable, failing=tuple(r.failing), conditions=tuple(r.conditions),
        ))
    return StabilityReport(name=params.name, channels=tuple(channels))


def _max_margin(c) -> float:
    """``float(np.max(hurwitz_margins(c)))``; for the classical families' channels (degree
    1-3, finite float64) over Python floats, without the arrays: the same values (``0.0 - v``
    rounds alike, and there are no NaN or negative zeros for the maximum to treat
    differently)."""
    if isinstance(c, np.ndarray) and c.dtype == np.float64 and 2 <= c.size <= 4:
        vals = _small_margins(c.tolist())
        if vals is not None:
            return max([0.0 - v for v in vals])
    return float(np.max(hurwitz_margins(c)))


def constraint_values(params, *, per_channel: bool = False) -> dict[str, float]:
    """The paper's stability constraints as values that are < 0 when satisfied.

    ``{"S.t.1": translational, "S.t.2": tilt, "S.t.3": rotational}``, each the largest
    :func:`hurwitz_margins` value over the group's channels and conditions (so < 0 iff every
    channel of the group is Hurwitz, positive = the largest scaled violation). With tilt
    coordination disabled, ``S.t.2`` is -1.0 (the most-satisfied value a scaled margin of a
    monic quadratic can take), so the vector keeps its length. ``per_channel=True`` returns
    ``{channel name: value}`` instead.
    """
    polys = channel_polynomials(params)
    per = {name: _max_margin(c) for name, (_, c) in polys.items()}
    if per_channel:
        return per
    out: dict[str, float] = {}
    for key, group in CONSTRAINT_GROUPS.items():
        vals = [per[n] for n, (g, _) in polys.items() if g == group]
        out[key] = max(vals) if vals else -1.0
    return out


def require_stable(params) -> StabilityReport:
    """Return :func:`check_params` of ``params``, or raise UnstableParametersError.

    The message is one line naming the first unstable channel, its failing condition and
    its polynomial.
    """
    report = check_params(params)
    bad = report.unstable
    if bad:
        c = bad[0]
        cond = next(x for x in c.conditions if not x.ok)
        more = f" (and {len(bad) - 1} more channel(s))" if len(bad) > 1 else ""
        raise UnstableParametersError(
            f"parameters {report.name!r}: channel {c.name} is unstable: expected {cond.name}, "
            f"got {cond.value:.6g} (polynomial {c.polynomial}){more}"
        )
    return report
