"""Exceptions raised for bad input, bad configuration and impossible geometry.

Every error the command line reports is one of these: it prints ``str(err)`` on one line
and exits with ``err.exit_code``. Anything else is an internal error (exit code 3).
"""

from __future__ import annotations

__all__ = [
    "GeoGraspError",
    "InputError",
    "ConfigError",
    "GeometryError",
    "EXIT_OK",
    "EXIT_USAGE",
    "EXIT_INVALID",
    "EXIT_INTERNAL",
]

EXIT_OK = 0
EXIT_INVALID = 2  # invalid input file, configuration or geometry (also click's usage errors)
EXIT_USAGE = 2
EXIT_INTERNAL = 3


class GeoGraspError(ValueError):
    """Base class: a problem with what the user gave us, reported in one line.

    Parameters
    ----------
    message : str
        What is wrong, e.g. ``"expected (N, 3) points, got (10, 2)"``.
    source : str, optional
        The file (or key path) the problem is in; prefixed to the message.
    hint : str, optional
        What the user can do about it; appended to the message.
    """

    exit_code = EXIT_INVALID

    def __init__(self, message: str, source: str | None = None, hint: str | None = None):
        self.message = message
        self.source = source
        self.hint = hint
        text = f"{source}: {message}" if source else message
        if hint:
            text = f"{text} (hint: {hint})"
        super().__init__(_one_line(text))


def _one_line(text: str) -> str:
    """The text with control characters and line separators (a file name may hold them)
    escaped, so that the error stays on one line; other characters (a no-break space) are kept."""
    if not any(_breaks(c) for c in text):
        return text
    return "".join(repr(c)[1:-1] if _breaks(c) else c for c in text)


def _breaks(c: str) -> bool:
    """A C0 or C1 control character, or a Unicode line or paragraph separator."""
    code = ord(c)
    return code < 0x20 or 0x7F <= code < 0xA0 or code in (0x2028, 0x2029)


class InputError(GeoGraspError):
    """A scene file, image or array that is missing, unreadable or malformed."""


class ConfigError(GeoGraspError):
    """A gripper YAML, intrinsics file or stage parameter that is invalid."""


class GeometryError(GeoGraspError):
    """Input that is well-formed but geometrically impossible (e.g. wrong units, no points left)."""
