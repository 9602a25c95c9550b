"""How a flight's settings check themselves: a choice among names (check_choice), and
numbers within limits (check_numbers: one rule for Latency, Physics, Spread, Imu and
Sensor, each of which names its fields and their limits)."""

from __future__ import annotations

import math


def check_numbers(settings, owner: str, limits: dict[str, float], must: str = "in [0, {high:g}]",
                  finite: bool = True) -> None:
    """ValueError unless each field of ``settings`` named in ``limits`` is a number from 0 to
    its limit (and finite, unless ``finite`` is False: then inf passes where the limit is
    inf).  The message says ``{owner} {name} must be {must}``, ``{high}`` being the limit."""
    for name, high in limits.items():
        value = getattr(settings, name)
        number = isinstance(value, (int, float)) and not math.isnan(value) and (math.isfinite(value) or not finite)
        if not (number and 0 <= value <= high):
            raise ValueError(f"{owner} {name} must be {must.format(high=high)}, got {value!r}")


def check_choice(what: str, value, choices: tuple[str, ...]) -> None:
    """ValueError unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{what} must be one of {', '.join(choices)}, got {value!r}")
