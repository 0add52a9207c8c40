"""A package's names imported on first use (PEP 562), so that importing the package loads none of
its heavy modules: ``bilateral --help`` and ``bilateral simulate`` start without dask or matplotlib."""

from __future__ import annotations

import importlib


def exports(package: str, namespace: dict, where: dict):
    """``(__getattr__, __dir__)`` for ``package`` whose module globals are ``namespace``: ``where`` maps
    each exported name to the submodule (relative, without the dot) that defines it."""

    def __getattr__(name: str):
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{module}", package), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(namespace.get("__all__", ())))

    return __getattr__, __dir__
