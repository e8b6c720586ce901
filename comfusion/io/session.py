"""When a trial was captured, as its C3D parameters record it.

Accepted: ``PROCESSING:Creation date`` with ``Creation time`` (the Qualisys trial processed by
pyCGM2 in ../shared/data carries ``2020-05-13``, ``11:57:07``), else ``TRIAL:DATE`` with
``TRIAL:TIME``. A value that is not a calendar date with a four-digit year, or whose day and
month cannot be told apart (03/04/2021), is not taken: on a clinical report a wrong date is
worse than "unknown", and the report then says where its date came from instead.
"""

from __future__ import annotations

import re
from datetime import date

from .parameters import strings

__all__ = ["session_date"]

# (group, date parameter, time parameter), in the order they are believed
_DATE_PARAMETERS = (
    ("PROCESSING", "Creation date", "Creation time"),
    ("TRIAL", "DATE", "TIME"),
)
_YEAR_FIRST = re.compile(r"^(\d{4})[-/.](\d{1,2})[-/.](\d{1,2})$")
_YEAR_LAST = re.compile(r"^(\d{1,2})[-/.](\d{1,2})[-/.](\d{4})$")
_TIME = re.compile(r"^(\d{1,2}):(\d{2})(?::(\d{2}))?")


def _iso_date(text: str) -> str | None:
    """``text`` as an ISO date (YYYY-MM-DD), or None when it is not one unambiguously."""
    text = text.strip()
    if match := _YEAR_FIRST.match(text):
        year, month, day = (int(g) for g in match.groups())
    elif match := _YEAR_LAST.match(text):
        first, second, year = (int(g) for g in match.groups())
        if first > 12 >= second:
            day, month = first, second
        elif second > 12 >= first:
            month, day = first, second
        elif first == second:
            day = month = first
        else:
            return None  # 03/04/2021: March or April
    else:
        return None
    try:
        return date(year, month, day).isoformat()
    except ValueError:
        return None


def _clock_time(text: str) -> str | None:
    """``text``'s leading HH:MM[:SS] as HH:MM:SS, or None."""
    match = _TIME.match(text.strip())
    if not match:
        return None
    hour, minute, second = (int(g) if g else 0 for g in match.groups())
    if hour > 23 or minute > 59 or second > 59:
        return None
    return f"{hour:02d}:{minute:02d}:{second:02d}"


def session_date(params: dict) -> tuple[str | None, str | None]:
    """The capture date of a trial from its parameter dict: ``("YYYY-MM-DD[ HH:MM:SS]",
    "GROUP:parameter")``, or ``(None, None)`` when no parameter records one unambiguously."""
    for group, date_name, time_name in _DATE_PARAMETERS:
        written = strings(params, group, date_name)
        day = _iso_date(written[0]) if written else None
        if day is None:
            continue
        clock = strings(params, group, time_name)
        time = _clock_time(clock[0]) if clock else None
        return (f"{day} {time}" if time else day), f"{group}:{date_name}"
    return None, None
