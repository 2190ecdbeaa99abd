"""Optional dependencies, imported when first needed: a missing one is an ``ImportError``
that says which extra provides it."""

from __future__ import annotations

import importlib
from types import ModuleType


def optional(module: str, hint: str) -> ModuleType:
    """``module`` imported, or an ``ImportError`` with ``hint`` (what to install)."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(hint) from exc
