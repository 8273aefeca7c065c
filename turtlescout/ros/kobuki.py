"""The ``kobuki_msgs`` that turtlescout ships: ``kobuki_msgs/BumperEvent`` and nothing else.

A TurtleBot 2 reports its bumpers as ``kobuki_msgs/BumperEvent`` on
``/mobile_base/events/bumper``. Debian packages ROS 1 but not ``kobuki_msgs``, so
turtlescout carries a minimal catkin package of its own (the ``kobuki_msgs`` data
folder beside this module: ``package.xml``, ``CMakeLists.txt`` and
``msg/BumperEvent.msg``, the upstream definition word for word). It has two uses:

1. **Building a team's C++ node.** A contest node (``contest1.cpp``) includes
   ``<kobuki_msgs/BumperEvent.h>``. :func:`write_package` copies the package into a
   catkin workspace's ``src/``, and ``catkin_make`` generates that header next to the
   team's own package::

       from turtlescout.ros.kobuki import write_package
       write_package(Path("~/catkin_ws/src").expanduser())

2. **Publishing bumper events from Python.** rospy needs the message *class*;
   :func:`bumper_event_class` builds it at run time from the same text with
   ``genpy.dynamic.generate_dynamic``, so nothing has to be built or installed for
   the Python side. (genpy is Debian's ``python3-genpy``: run this with Debian's
   python3, or a venv made from it with ``--system-site-packages``.)

Both sides derive the message's md5sum from the one ``.msg`` text, and it is the
real ``kobuki_msgs``' (:data:`BUMPER_EVENT_MD5`), so a node built here talks to the
Python class, and either talks to a real Kobuki driver: ROS 1 connects a publisher
and a subscriber only when their types' md5sums agree.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
from importlib import resources
from pathlib import Path

from turtlescout.errors import input_error

PACKAGE_NAME = "kobuki_msgs"
BUMPER_EVENT_TYPE = "kobuki_msgs/BumperEvent"
# The md5sum the real kobuki_msgs' generators give BumperEvent (gencpp, genpy, ...).
BUMPER_EVENT_MD5 = "ffe360cd50f14f9251d9844083e72ac5"
# The package's files, relative to its folder (the only ones write_package copies).
PACKAGE_FILES = ("package.xml", "CMakeLists.txt", "msg/BumperEvent.msg")


def _shipped(relative: str) -> bytes:
    """The bytes of one file of the shipped package."""
    node = resources.files("turtlescout.ros").joinpath(PACKAGE_NAME)
    for part in relative.split("/"):
        node = node.joinpath(part)
    return node.read_bytes()


def bumper_event_text() -> str:
    """The text of the shipped ``msg/BumperEvent.msg``.

    Returns
    -------
    str
        The message definition, comments included, exactly as upstream has it.
    """
    return _shipped("msg/BumperEvent.msg").decode("utf-8")


def _differences(package: Path) -> list[str]:
    """The shipped files that ``package`` lacks or holds with other contents."""
    wrong = []
    for relative in PACKAGE_FILES:
        target = package / relative
        try:
            same = target.read_bytes() == _shipped(relative)
        except OSError:
            same = False
        if not same:
            wrong.append(relative)
    return wrong


def write_package(directory: Path) -> Path:
    """Copy the shipped ``kobuki_msgs`` catkin package into ``directory/kobuki_msgs``.

    ``directory`` (typically a catkin workspace's ``src/``) is created if it is
    missing. A ``kobuki_msgs`` already there is left alone when it holds exactly
    the shipped files, and is an error otherwise (it is never overwritten). The
    copy is made in a temporary folder beside it and renamed into place, so an
    interrupted call leaves no half-written package.

    Parameters
    ----------
    directory : Path
        The folder to put the package in.

    Returns
    -------
    Path
        The package's folder, ``directory / "kobuki_msgs"``.

    Raises
    ------
    InputError
        One line naming the path, when ``directory`` is not a writable folder or
        holds a ``kobuki_msgs`` that differs from the shipped one.
    """
    directory = Path(directory)
    package = directory / PACKAGE_NAME
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise input_error(str(directory), "", "not a directory") from None
    except OSError as e:
        raise input_error(str(directory), "", f"cannot create: {e.strerror}") from None
    if package.exists() or package.is_symlink():
        if not package.is_dir():
            raise input_error(str(package), "", "exists and is not a directory") from None
        wrong = _differences(package)
        if wrong:
            raise input_error(
                str(package), "",
                f"exists and differs from turtlescout's kobuki_msgs ({', '.join(wrong)});"
                " remove it or write elsewhere",
            )
        return package
    staging = None
    try:
        staging = Path(tempfile.mkdtemp(prefix=".kobuki_msgs.", dir=directory))
        for relative in PACKAGE_FILES:
            target = staging / relative
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(_shipped(relative))
        staging.chmod(0o755)  # mkdtemp makes it 0700; a package folder is world-readable
        os.rename(staging, package)
        staging = None
    except OSError as e:
        raise input_error(str(directory), "",
                          f"cannot write {PACKAGE_NAME}: {e.strerror}") from None
    finally:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
    return package


@functools.cache
def bumper_event_class() -> type:
    """The rospy message class ``kobuki_msgs/BumperEvent``, built from the shipped text.

    The class is generated once (``genpy.dynamic.generate_dynamic``) and cached. Its
    ``_type`` is ``"kobuki_msgs/BumperEvent"``, its ``_md5sum`` the real package's,
    and it has the constants ``LEFT``, ``CENTER``, ``RIGHT``, ``RELEASED``, ``PRESSED``
    and the fields ``bumper`` and ``state``::

        BumperEvent = bumper_event_class()
        pub = rospy.Publisher("/mobile_base/events/bumper", BumperEvent, queue_size=10)
        pub.publish(BumperEvent(bumper=BumperEvent.CENTER, state=BumperEvent.PRESSED))

    Returns
    -------
    type
        A ``genpy.Message`` subclass.

    Raises
    ------
    ImportError
        When genpy cannot be imported (it is Debian's ``python3-genpy``, for Debian's
        python3 only).
    RuntimeError
        When the generated md5sum is not the real ``kobuki_msgs``' (a damaged
        ``BumperEvent.msg``).
    """
    try:
        import genpy.dynamic
    except ImportError as e:
        raise ImportError(
            f"{BUMPER_EVENT_TYPE} for rospy needs genpy ({e}): install Debian's "
            "python3-genpy and run Debian's python3 (or a venv made from it with "
            "--system-site-packages)"
        ) from e
    cls = genpy.dynamic.generate_dynamic(BUMPER_EVENT_TYPE, bumper_event_text())[
        BUMPER_EVENT_TYPE
    ]
    if cls._md5sum != BUMPER_EVENT_MD5:
        raise RuntimeError(
            f"{BUMPER_EVENT_TYPE}: md5sum {cls._md5sum} is not kobuki_msgs' {BUMPER_EVENT_MD5}"
        )
    return cls
