"""Lengths on the command line: metres, or a number with a unit (2cm, 20mm, 0.02m).

The one parser of object offsets for `demo --offset` and `bench --offsets`, and
the workspace bound that the scenario checks too: an object moved further than
`MAX_OFFSET` from its planned pose is out of the hand's reach, and a bare
number above it is almost always a unit slip (2 meaning 2 cm).
"""

from __future__ import annotations

import math

from coorgrasp_drake.exceptions import ConfigError

MAX_OFFSET = 0.1  # m
_UNITS = (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0))


def parse_offset(text: str, flag: str = "--offset") -> float:
    """'2cm' -> 0.02, '0.02' -> 0.02 (m); ConfigError naming `flag` for anything else."""
    item = text.strip().lower()
    number, scale, unit = item, 1.0, ""
    for suffix, factor in _UNITS:
        if item.endswith(suffix):
            number, scale, unit = item[:-len(suffix)], factor, suffix
            break
    try:
        value = float(number) * scale
    except ValueError:
        raise ConfigError(flag, text, "give a distance in m or with a unit: 0.02, 2cm or "
                          "20mm") from None
    if not math.isfinite(value) or value < 0:
        raise ConfigError(flag, text, "an offset is a distance >= 0; its direction is set "
                          "apart (demo --direction 0..7, 45 deg apart; bench runs all 8)")
    if value > MAX_OFFSET:
        hint = f"; did you mean {text}cm?" if not unit and value / 100 <= MAX_OFFSET else ""
        raise ConfigError(flag, text, f"{value:g} m is beyond the workspace (at most "
                          f"{100 * MAX_OFFSET:g} cm from the planned pose){hint}")
    return round(value, 9)
