"""Package names that load on first use, so that a light module of a package (its options, for
the Blender properties and the command line) imports without the package's heavy ones."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(package: str, exports: dict[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: name ``n`` of ``exports`` is imported from the
    submodule ``exports[n]`` when first read.

    Raises (from the returned function):
        AttributeError: a name that is not exported, as for any module.
    """

    def __getattr__(name: str) -> Any:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f".{exports[name]}", package), name)

    return __getattr__
