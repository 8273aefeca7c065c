"""Loading a class named by a ``package.module:Class`` string (controllers, mappers)."""

from __future__ import annotations

import importlib

from turtlescout.errors import InputError


def import_class(target: str, kind: str, known: dict) -> type:
    """The class named by ``package.module:Class`` (``kind`` and ``known`` for errors).

    A file name instead of the module's (``my_bot.py:Bouncer``, ``bots/my_bot.py:B``),
    or a module not found on the import path, is an :class:`InputError` saying what to
    write or where to run from.
    """
    if ":" not in target:
        names = ", ".join(known)
        raise InputError(f"unknown {kind} '{target}' (expected {names} or module:Class)")
    module_name, _, class_name = target.partition(":")
    hint = _file_name_hint(module_name, class_name)
    if hint:
        raise InputError(f"{kind} {target}: {hint}")
    try:
        module = importlib.import_module(module_name)
    except (ImportError, ValueError, TypeError) as exc:  # (ValueError, TypeError: "", ".x")
        where = ""
        if isinstance(exc, ModuleNotFoundError) and _on_the_way(exc.name, module_name):
            top = module_name.split(".")[0]
            where = (f" (run from the folder holding {top}.py or {top}/, or put that "
                     f"folder on PYTHONPATH)")
        raise InputError(f"cannot import {kind} module '{module_name}': {exc}{where}") from None
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise InputError(f"{kind} module '{module_name}' has no class '{class_name}'")
    return cls


def _file_name_hint(module_name: str, class_name: str) -> str | None:
    """What to give instead of a file name (``my_bot.py``, ``bots/my_bot.py``), or None
    for a module name."""
    path = module_name.replace("\\", "/")
    if not (path.endswith(".py") or "/" in path):
        return None
    folder, _, file = path.rpartition("/")
    stem = file.removesuffix(".py")
    where = (f"run from {folder}/ or put that folder" if folder not in ("", ".")
             else f"run from the folder holding {file} or put that folder")
    return f"give the module name, {stem}:{class_name}, and {where} on PYTHONPATH"


def _on_the_way(missing: str | None, module_name: str) -> bool:
    """Whether the module not found is ``module_name`` or a package it is in (not some
    other module that it imports)."""
    parts = module_name.split(".")
    return missing in {".".join(parts[:i]) for i in range(1, len(parts) + 1)}
