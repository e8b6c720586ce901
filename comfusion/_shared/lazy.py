"""Lazy re-exports for package ``__init__`` modules (PEP 562).

A package that re-exports names from modules with heavy imports (h5py, pandas, scipy, the whole
pipeline) would otherwise import them whenever any of its light modules is imported, e.g. by the
command line's parent process. ``lazy_exports`` imports a name's module on first access.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package`` exporting each name of ``exports`` from
    the module it maps to (relative to the package, e.g. ``".writers"``)."""

    def __getattr__(name: str) -> object:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(exports[name], package), name)

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__
