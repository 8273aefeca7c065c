"""User-facing errors: one line naming the file and field, exit code 2; and the one
rule of what counts as a number."""

import math
import numbers


class InputError(Exception):
    """Bad input from the user (a file, a flag, a controller name).

    The message is a single line such as
    ``arena.yaml: obstacles[3].radius: must be > 0``.
    """

    exit_code = 2


def first_line(exc: BaseException) -> str:
    """The first line of ``exc``'s message, or its type's name when it has none (for a
    one-line error that quotes another's)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def input_error(source: str, where: str, problem: str) -> InputError:
    """Build an :class:`InputError` as ``source: where: problem``."""
    parts = [p for p in (source, where, problem) if p]
    return InputError(": ".join(parts))


def as_number(value: object) -> float | None:
    """``value`` as a float if it is a real number (an int, a float, a numpy scalar;
    never a bool), else None. An int too large for a float is ``inf`` with its sign;
    whether a number must be finite, or of a sign, is the caller's rule."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    try:
        return float(value)
    except OverflowError:  # (typeshed's numbers.Real declares no comparison with an int)
        return math.inf if value > 0 else -math.inf  # type: ignore[operator]
    except Exception:  # a Real whose __float__ raises
        return None


def check_number(value: object, name: str, *, positive: bool = False) -> float:
    """``value`` as a float if it is a finite number (not a bool) that is ``>= 0``, or
    ``> 0`` when ``positive``; else an :class:`InputError` such as
    ``time_limit_s: must be a finite number > 0, got nan``."""
    bound = "> 0" if positive else ">= 0"
    number = as_number(value)
    if number is None or not math.isfinite(number) or number < 0 or (positive and number == 0):
        raise InputError(f"{name}: must be a finite number {bound}, got {value!r}"
                         if not isinstance(value, int) or abs(value) < 10**30 else
                         f"{name}: must be a finite number {bound}, got a huge integer")
    return number
