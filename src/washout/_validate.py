"""Validation of numbers at the boundary, shared by the parameter dataclasses.

Each returns clean floats or raises ``error`` (a :class:`~washout.errors.WashoutError` subclass)
with one line: what was expected and what came.
"""

from __future__ import annotations

import math
import reprlib
import unicodedata

from washout.errors import ParameterError

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 8, 8, 6
_REPR.maxstring, _REPR.maxother = 60, 60


def show(value) -> str:
    """A short, printable ``repr`` of ``value`` for a message (nesting, length bounded).

    A value read from a file may be a list nested thousands deep or a megabyte of text; its full
    ``repr`` would be unreadable (or exceed the recursion limit).
    """
    try:
        text = _REPR.repr(value)
    except (RecursionError, ValueError):  # ValueError: int too large to convert to str
        text = f"<{type(value).__name__}>"
    return printable(text)


def printable(text, max_len: int = 200) -> str:
    """``text`` safe to print on a terminal: control and format characters (ANSI escapes, bidi
    overrides, NUL, newlines) shown as ``\\xNN``/``\\uNNNN`` escapes, cut to ``max_len``
    characters with an ellipsis."""
    text = str(text)
    out = []
    for ch in text:
        if unicodedata.category(ch)[0] in "CZ" and ch != " ":  # Cc Cf Cs Co Cn, Zl Zp
            out.append(ch.encode("unicode_escape").decode("ascii") if ord(ch) < 0x10000
                       else f"\\U{ord(ch):08x}")
        else:
            out.append(ch)
        if len(out) > max_len:
            return "".join(out[:max_len]) + "..."
    return "".join(out)


def number(value, name: str, *, positive: bool = False, nonneg: bool = False,
           allow_inf: bool = False, maximum: float | None = None, why: str = "",
           error: type[Exception] = ParameterError) -> float:
    """``value`` as a finite float (optionally > 0 or >= 0; ``allow_inf``: +-inf too, as for
    "no limit"; ``maximum``: ``|value| <= maximum`` unless infinite and allowed, ``why`` the
    reason given in the message, e.g. ``" (a gain above 10 ...)"``), or raise ``error`` naming
    it. NaN is never accepted."""
    if isinstance(value, float):  # the common case (a float is neither a bool nor text)
        v = float(value)
    else:
        if isinstance(value, bool):
            raise error(f"{name}: expected a number, got {show(value)}")
        # float("1e3") would accept text where TOML had quotes
        if isinstance(value, str | bytes):
            raise error(f"{name}: expected a number, got the text {show(value)}")
        try:
            v = float(value)
        except (TypeError, ValueError, OverflowError):
            raise error(f"{name}: expected a number, got {show(value)}") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise error(f"{name}: expected a finite number, got {show(value)}")
    if positive and not v > 0.0:
        raise error(f"{name}: expected a finite number > 0, got {show(value)}")
    if nonneg and not v >= 0.0:
        raise error(f"{name}: expected a finite number >= 0, got {show(value)}")
    if maximum is not None and abs(v) > maximum and not (allow_inf and math.isinf(v)):
        size = "" if (positive or nonneg) else " in magnitude"
        raise error(f"{name}: expected at most {maximum:g}{size}{why}, got {show(value)}")
    return v


def numbers(value, name: str, *, n: int | None = None,
            error: type[Exception] = ParameterError, **kwargs) -> tuple[float, ...]:
    """A sequence of :func:`number` (not a string; exactly ``n`` of them if given), a tuple."""
    if isinstance(value, str | bytes | dict):
        raise error(f"{name}: expected a list of numbers, got {show(value)}")
    try:
        items = list(value)
    except TypeError:
        raise error(f"{name}: expected a list of numbers, got {show(value)}") from None
    if n is not None and len(items) != n:
        raise error(f"{name}: expected {n} numbers, got {len(items)}")
    return tuple(number(x, name, error=error, **kwargs) for x in items)


# -- saved state (checkpoints): data, checked against a schema, never code -------------------

def _bit_generator_classes() -> dict:
    import numpy as np

    return {"PCG64": np.random.PCG64, "PCG64DXSM": np.random.PCG64DXSM,
            "Philox": np.random.Philox, "SFC64": np.random.SFC64, "MT19937": np.random.MT19937}


#: The random bit generators a saved state may name; each maps to its class here, so no name
#: read from a file is ever looked up as an attribute or called.
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")


def bit_generator(state, name: str = "rng", *, error: type[Exception] = ParameterError):
    """A numpy bit generator restored from its saved ``state`` dict (``bit_generator.state``).

    ``state["bit_generator"]`` must be one of :data:`BIT_GENERATORS`; the state is then given to
    that class's own ``state`` setter, which checks its fields. Anything else raises ``error``.
    """
    if not isinstance(state, dict):
        raise error(f"{name}: expected a table of random-generator state, got {show(state)}")
    kind = state.get("bit_generator")
    if not isinstance(kind, str) or kind not in BIT_GENERATORS:
        raise error(f"{name}.bit_generator: expected one of {', '.join(BIT_GENERATORS)}, got "
                    f"{show(kind)}")
    bg = _bit_generator_classes()[kind]()
    try:
        bg.state = state
    except (TypeError, ValueError, KeyError, OverflowError, AttributeError) as exc:
        raise error(f"{name}: not a valid {kind} state ({printable(exc, 80)})") from None
    return bg


def field(state, key: str, kind, name: str = "state", *,
          error: type[Exception] = ParameterError):
    """``state[key]`` if ``state`` is a dict holding it with a value of type ``kind`` (a type or
    tuple; ``int`` excludes ``bool``), else raise ``error`` naming ``name.key``."""
    if not isinstance(state, dict):
        raise error(f"{name}: expected a table, got {show(state)}")
    if key not in state:
        raise error(f"{name}: missing {key!r}")
    v = state[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if (isinstance(v, bool) and bool not in kinds) or not isinstance(v, kinds):
        want = " or ".join("null" if k is type(None) else k.__name__ for k in kinds)
        raise error(f"{name}.{key}: expected {want}, got {show(v)}")
    return v


def array(value, name: str, *, shape: tuple, allow_none: bool = False, dtype=float,
          error: type[Exception] = ParameterError):
    """``value`` (nested lists) as a numpy array of ``shape`` (``None`` entries: any size), its
    numbers finite or +-inf (NaN only as a float objective), or ``None`` if allowed."""
    import numpy as np

    if value is None and allow_none:
        return None
    if not isinstance(value, list):
        raise error(f"{name}: expected a list, got {show(value)}")
    try:
        a = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name}: expected a list of numbers (rectangular), got "
                    f"{show(value)}") from None
    if a.size == 0 and len(shape) > 1:
        a = a.reshape((0, *[s or 0 for s in shape[1:]]))
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape,
                                                                               strict=True)):
        want = " x ".join("n" if s is None else str(s) for s in shape)
        raise error(f"{name}: expected shape {want}, got {a.shape}")
    return a
