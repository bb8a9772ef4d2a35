"""Methods (Dif-VAR and baselines) behind one interface, registered by name."""

from __future__ import annotations

from difvar.methods.base import Method
from difvar.methods.difvar_flat import DifVarFlat

METHODS: dict[str, type[Method]] = {DifVarFlat.name: DifVarFlat}


def get_method(name: str) -> Method:
    """The method registered as ``name``."""
    if name not in METHODS:
        raise KeyError(f"unknown method {name!r}; known: {sorted(METHODS)}")
    return METHODS[name]()


__all__ = ["METHODS", "Method", "get_method"]
