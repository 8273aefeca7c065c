"""A submission's manifest, ``submission.yaml``: the team and the kind of its code.

One folder per team under the class folder::

    team7/
      submission.yaml      team: Team 7
                           kind: python          # or ros1, ros2
                           controller: explorer:Explorer

* ``python``: ``controller: module:Class``, the module (or package) in this folder.
* ``ros1``: a catkin package (C++ or rospy), built once with ``catkin_make`` against
  turtlescout's ``kobuki_msgs``; ``package:`` its name (default: ``package.xml``'s),
  ``node:`` what ``rosrun PACKAGE NODE`` starts. The package is this folder, or the
  folder ``path:`` names inside it.
* ``ros2``: an ``rclpy`` node: ``command:`` run in this folder (``python3 node.py``;
  ``python3`` is the grader's ROS 2 Python), or ``module:`` (``python3 -m MODULE``).

Every error is one line naming the file and the field.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

from turtlescout.errors import InputError

MANIFEST = "submission.yaml"
KINDS = ("python", "ros1", "ros2")
MAX_MANIFEST_BYTES = 64 << 10
FIELDS = {
    "python": {"team", "kind", "controller"},
    "ros1": {"team", "kind", "package", "node", "path"},
    "ros2": {"team", "kind", "command", "module"},
}
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_DOTTED = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class Submission:
    """One team's submission, as its manifest says.

    Attributes
    ----------
    team : str
        The team's name, for people.
    slug : str
        A file-safe, unique name for its folders and job keys (from the folder name).
    folder : Path
        The submission's folder (absolute).
    kind : str
        ``python``, ``ros1`` or ``ros2``.
    controller : str or None
        ``module:Class`` (python).
    package, node, path : str or None
        The catkin package, its ``rosrun`` executable and its folder in ``folder`` (ros1).
    command : tuple of str
        The node's command (ros2), ``python3 -m MODULE`` for ``module:``.
    """

    team: str
    slug: str
    folder: Path
    kind: str
    controller: str | None = None
    package: str | None = None
    node: str | None = None
    path: str | None = None
    command: tuple[str, ...] = ()

    @property
    def ros(self) -> str | None:
        """The ROS generation, ``"1"`` or ``"2"``; None for a Python controller."""
        return {"ros1": "1", "ros2": "2"}.get(self.kind)


def slug_of(name: str) -> str:
    """``name`` made file-safe: ASCII letters, digits, ``-`` and ``_`` (others become ``_``)."""
    safe = "".join(c if (c.isascii() and c.isalnum()) or c in "-_" else "_" for c in name)
    return safe.strip("_")[:64] or "team"


def read_submission(folder: Path) -> Submission:
    """The :class:`Submission` in ``folder``, from its ``submission.yaml``.

    Raises
    ------
    InputError
        No manifest, YAML that does not parse, an unknown or missing field, a wrong
        type, or a ``controller``/``command`` that names nothing in the folder.
    """
    import yaml

    folder = Path(folder).absolute()
    path = folder / MANIFEST
    if not path.is_file():
        raise InputError(f"{path}: no {MANIFEST} (team, kind and what to run)")
    try:
        if path.stat().st_size > MAX_MANIFEST_BYTES:
            raise InputError(f"{path}: larger than {MAX_MANIFEST_BYTES >> 10} KiB")
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read it: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise InputError(f"{path}: not valid YAML{where}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping with team, kind, ...")

    def text(name: str, required: bool = False) -> str | None:
        value = data.get(name)
        if value is None:
            if required:
                raise InputError(f"{path}: {name}: missing")
            return None
        if not isinstance(value, str) or not value.strip() or len(value) > 200:
            raise InputError(f"{path}: {name}: expected a non-empty string of at most 200 "
                             f"characters, got {value!r}"[:300])
        return value.strip()

    team = text("team", required=True)
    kind = text("kind", required=True)
    if kind not in KINDS:
        raise InputError(f"{path}: kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    unknown = sorted(str(k) for k in data if k not in FIELDS[kind])
    if unknown:
        raise InputError(f"{path}: {unknown[0]}: not a field of a {kind} submission "
                         f"(fields: {', '.join(sorted(FIELDS[kind]))})")
    assert team is not None
    slug = slug_of(folder.name)
    if kind == "python":
        target = text("controller", required=True) or ""
        module, colon, cls = target.partition(":")
        if not colon or not _DOTTED.match(module) or not _NAME.match(cls):
            raise InputError(f"{path}: controller: expected module:Class, got {target!r}")
        top = module.split(".")[0]
        if not ((folder / f"{top}.py").is_file() or (folder / top).is_dir()):
            raise InputError(f"{path}: controller: no {top}.py or {top}/ in {folder}")
        return Submission(team, slug, folder, kind, controller=target)
    if kind == "ros1":
        sub = text("path")
        package_dir = (folder / sub) if sub else folder
        if sub and (Path(sub).is_absolute() or ".." in Path(sub).parts):
            raise InputError(f"{path}: path: expected a folder inside the submission, "
                             f"got {sub!r}")
        if not (package_dir / "package.xml").is_file():
            raise InputError(f"{path}: path: no package.xml in {package_dir}")
        package = text("package") or _package_name(package_dir / "package.xml")
        node = text("node", required=True) or ""
        for name, value in (("package", package), ("node", node)):
            if not re.match(r"^[A-Za-z0-9_.-]+$", value):
                raise InputError(f"{path}: {name}: expected a ROS name, got {value!r}")
        return Submission(team, slug, folder, kind, package=package, node=node, path=sub)
    command, module_name = text("command"), text("module")
    if (command is None) == (module_name is None):
        raise InputError(f"{path}: command: give command (python3 node.py) or module, "
                         "not both or neither")
    if module_name is not None:
        if not _DOTTED.match(module_name):
            raise InputError(f"{path}: module: expected a dotted module name, "
                             f"got {module_name!r}")
        argv: tuple[str, ...] = ("python3", "-m", module_name)
    else:
        try:
            argv = tuple(shlex.split(command or ""))
        except ValueError as exc:
            raise InputError(f"{path}: command: {exc}") from None
        if not argv:
            raise InputError(f"{path}: command: empty")
    return Submission(team, slug, folder, kind, command=argv)


def _package_name(package_xml: Path) -> str:
    """The ``<name>`` of a catkin ``package.xml``."""
    import xml.etree.ElementTree as ET

    try:
        name = ET.parse(package_xml).getroot().findtext("name")
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"{package_xml}: not a readable package.xml: {exc}") from None
    if not name or not name.strip():
        raise InputError(f"{package_xml}: name: missing")
    return name.strip()


def find_submissions(class_dir: Path) -> list[Path]:
    """The submission folders of ``class_dir``: its sub-folders, sorted, hidden ones
    (``.name``) skipped.

    Raises
    ------
    InputError
        ``class_dir`` is no folder, or holds no sub-folder.
    """
    class_dir = Path(class_dir)
    if not class_dir.is_dir():
        raise InputError(f"{class_dir}: no such folder (one sub-folder per team)")
    folders = sorted(p for p in class_dir.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not folders:
        raise InputError(f"{class_dir}: no submission folders in it (one per team, each "
                         f"with a {MANIFEST})")
    return folders
