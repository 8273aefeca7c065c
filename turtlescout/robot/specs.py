"""Loading a class named by a ``package.module:Class`` string (controllers, mappers)."""

from __future__ import annotations

import importlib

from turtlescout.errors import InputError


def import_class(target: str, kind: str, known: dict) -> type:
    """The class named by ``package.module:Class`` (``kind`` and ``known`` for errors)."""
    if ":" not in target:
        names = ", ".join(known)
        raise InputError(f"unknown {kind} '{target}' (expected {names} or module:Class)")
    module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise InputError(f"cannot import {kind} module '{module_name}': {exc}") from None
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise InputError(f"{kind} module '{module_name}' has no class '{class_name}'")
    return cls
