"""Cueing families beside the classical washout: one module each, registered here.

A family is a parameter section of :class:`~washout.params.WashoutParams` (``params.family``),
a subclass of :class:`~washout.params.CueingFamily` that also holds the algorithm's entry points
(batch ``run``, streaming ``stream``, extra stability channels, a default tuning space). The
classical parts of ``WashoutParams`` (scaling, tilt, filters) stay available to a family that
builds on them (the adaptive washout does) and are ignored by one that does not.

=============  ==========================  =================================================
section        module                      what
=============  ==========================  =================================================
(none)         :mod:`washout.cueing`       classical and improved washout (the paper)
``adaptive``   :mod:`.adaptive`            coordinated adaptive washout (Parrish et al. 1975;
                                           Nahon & Reid 1990): classical filters, gains
                                           adapted by steepest descent
``optimal``    :mod:`.optimal`             LQ filter with the vestibular models in the loop,
                                           Riccati solved offline (Sivan et al. 1982; Reid &
                                           Nahon 1985; Telban & Cardullo 2005)
``nonlinear``  :mod:`.nonlinear`           the optimal problem with a state-dependent weight,
                                           gain scheduled (Telban & Cardullo 2005)
``mpc``        :mod:`.mpc`                 model-predictive cueing, the platform's limits as
                                           constraints (``docs/mpc.md``)
=============  ==========================  =================================================

Shared code of adaptive, optimal and nonlinear: :mod:`._lq` (the LQ problem), :mod:`._shared`
(scaled input, felt motion).

To add a family: write ``washout/families/NAME.py`` with its ``CueingFamily`` subclass (class
attribute ``section = "NAME"``) and a ``PRESETS = {name: factory}`` dict of full
``WashoutParams``, then add the module name to ``MODULES`` below.
"""

from __future__ import annotations

import importlib
from functools import cache

#: Family modules, in the order presets are listed.
MODULES: tuple[str, ...] = ("adaptive", "optimal", "nonlinear", "mpc")


@cache
def _modules():
    return tuple(importlib.import_module(f"washout.families.{m}") for m in MODULES)


def sections() -> dict[str, type]:
    """``{TOML section name: CueingFamily subclass}`` of every registered family (a new dict
    each call; the scan of the modules is done once)."""
    return dict(_sections(_modules()))


@cache
def _sections(modules: tuple) -> dict[str, type]:
    out = {}
    for mod in modules:
        for obj in vars(mod).values():
            sec = getattr(obj, "section", None)
            if isinstance(obj, type) and isinstance(sec, str) and obj.__module__ == mod.__name__:
                out[sec] = obj
    return out


def presets() -> dict:
    """``{preset name: factory}`` of every registered family."""
    out = {}
    for mod in _modules():
        out.update(getattr(mod, "PRESETS", {}))
    return out
