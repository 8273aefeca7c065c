"""User-facing errors: one line naming the file and field, exit code 2."""


class InputError(Exception):
    """Bad input from the user (a file, a flag, a controller name).

    The message is a single line such as
    ``arena.yaml: obstacles[3].radius: must be > 0``.
    """

    exit_code = 2


def input_error(source: str, where: str, problem: str) -> InputError:
    """Build an :class:`InputError` as ``source: where: problem``."""
    parts = [p for p in (source, where, problem) if p]
    return InputError(": ".join(parts))
