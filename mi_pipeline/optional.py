"""Lazy imports of the optional extras, with one clear line naming the extra to install."""

from __future__ import annotations

import importlib
from types import ModuleType


def require(module: str, extra: str, feature: str, also: tuple[str, ...] = ()) -> ModuleType:
    """Import ``module`` (and check ``also``), or raise ImportError naming ``pip install 'mi_pipeline[extra]'``."""
    try:
        for name in also:
            importlib.import_module(name)
        return importlib.import_module(module)
    except ImportError:
        needed = " and ".join((module, *also))
        raise ImportError(f"{feature} needs {needed}: pip install 'mi_pipeline[{extra}]'") from None
