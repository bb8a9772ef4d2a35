"""Methods (Dif-VAR and baselines) behind one interface, registered by name
(:data:`difvar.config.MethodName` lists the names)."""

from __future__ import annotations

from typing import get_args

from difvar.config import MethodName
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
if set(METHODS) != set(get_args(MethodName)):  # the configs and the CLI name them
    raise RuntimeError(f"difvar.config.MethodName {get_args(MethodName)} != {sorted(METHODS)}")


def get_method(name: str) -> Method:
    """The method registered as ``name``."""
    if name not in METHODS:
        raise KeyError(f"unknown method {name!r}; known: {sorted(METHODS)}")
    return METHODS[name]()


__all__ = ["METHODS", "Method", "get_method"]
