"""Methods (Dif-VAR and baselines) behind one interface, registered by name."""

from __future__ import annotations

from difvar.methods.anr import ANR
from difvar.methods.base import Method
from difvar.methods.difvar_flat import DifVarFlat
from difvar.methods.e2e import E2E
from difvar.methods.hier import DifVarHier
from difvar.methods.oracle import Oracle
from difvar.methods.var import VAR

METHODS: dict[str, type[Method]] = {
    m.name: m for m in (DifVarFlat, DifVarHier, VAR, E2E, ANR, Oracle)
}


def get_method(name: str) -> Method:
    """The method registered as ``name``."""
    if name not in METHODS:
        raise KeyError(f"unknown method {name!r}; known: {sorted(METHODS)}")
    return METHODS[name]()


__all__ = ["METHODS", "Method", "get_method"]
