"""The sandbox's first command, inside bubblewrap and its seccomp filter: set the
resource limits, leave uid 0 (for uid 65534) when started as root, make HOME, and
exec the user's command.

Run as ``python -I -S launch.py SPEC -- COMMAND...`` (SPEC: JSON with ``rlimits``,
``uid``, ``gid``, ``home``, ``cwd``); it imports nothing but the standard library.
"""

from __future__ import annotations

import json
import os
import resource
import sys


def main(argv: list[str]) -> None:
    """Apply SPEC (``argv[1]``), then exec the command after ``--``."""
    spec = json.loads(argv[1])
    command = argv[argv.index("--", 2) + 1:]
    for name, (soft, hard) in spec["rlimits"].items():
        resource.setrlimit(getattr(resource, name), (soft, hard))
    if spec.get("uid") is not None:  # leaving uid 0 drops every capability left
        os.setgroups([])
        os.setresgid(spec["gid"], spec["gid"], spec["gid"])
        os.setresuid(spec["uid"], spec["uid"], spec["uid"])
    os.makedirs(spec["home"], 0o700, exist_ok=True)
    try:
        os.chdir(spec["cwd"])
    except OSError:  # hidden, or not searchable by this uid
        os.chdir(spec["home"])
    try:
        os.execvp(command[0], command)
    except OSError as exc:
        print(f"turtlescout sandbox: {command[0]}: {exc.strerror}", file=sys.stderr)
        os._exit(127)


if __name__ == "__main__":
    main(sys.argv)
