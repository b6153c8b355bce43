"""Errors raised by skelfix.

Hierarchy::

    SkelfixError                 base of everything skelfix raises on purpose
    ├── FormatError              a file's content is not what its format allows
    │   └── TruncatedFileError   the file ends early; ``partial`` holds what was read
    ├── UnknownFormatError       no reader or writer for the file / name given
    ├── RecordingError           a recording breaks the data model's rules
    ├── MethodError              an unknown method, preset or setting, or a bad value for one
    ├── ConfigError              an option or argument out of its range, or malformed
    │   └── UnknownNameError     no joint, topology, motion ... of that name (also a KeyError)
    ├── MissingExtraError        an optional dependency is not installed; names the extra
    ├── CameraError              a camera or video that cannot be opened or read
    └── IngestError              a message from a capture bridge refused; ``reason`` says why

Those that are also a :class:`ValueError` (or :class:`KeyError`, :class:`ModuleNotFoundError`)
are so for callers that catch the builtin. The command line turns any :class:`SkelfixError`, and
an :class:`OSError`, into exit code 2 and a one-line message; anything else is a bug and shows
its traceback.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .model.recording import Recording

__all__ = [
    "CameraError",
    "ConfigError",
    "FormatError",
    "IngestError",
    "MethodError",
    "MissingExtraError",
    "RecordingError",
    "SkelfixError",
    "TruncatedFileError",
    "UnknownFormatError",
    "UnknownNameError",
]


class SkelfixError(Exception):
    """Base class of the errors skelfix raises on purpose. ``parameter``: the argument or
    setting at fault, when one is (a front end names its own option for it)."""

    def __init__(self, *args: object, parameter: str | None = None) -> None:
        super().__init__(*args)
        self.parameter = parameter


class RecordingError(SkelfixError, ValueError):
    """A recording (arrays, ids, times) breaks the data model's rules."""


class MethodError(SkelfixError, ValueError):
    """A method spec names no method, preset or setting, or gives a setting a bad value."""


class ConfigError(SkelfixError, ValueError):
    """An option, setting or argument is malformed or out of its range; the message names the
    parameter (not a command-line flag) and what it accepts."""


class UnknownNameError(ConfigError, KeyError):
    """No joint, topology, motion or other named thing of that name; the message lists the
    known ones."""

    def __str__(self) -> str:  # KeyError's own quotes the message
        return str(self.args[0]) if self.args else ""


class MissingExtraError(SkelfixError, ModuleNotFoundError):
    """An optional dependency is not installed; the message names the extra that brings it."""


class CameraError(SkelfixError):
    """A camera or video that cannot be opened or read, or a missing camera extra."""


class IngestError(SkelfixError, ValueError):
    """A message from a capture bridge was refused; ``reason`` is one of the ingest schema's
    drop reasons (:data:`skelfix.sources.ingest_schema.DROP_REASONS`)."""

    def __init__(self, reason: str, detail: str) -> None:
        self.reason = reason
        super().__init__(f"{reason}: {detail}")


class UnknownFormatError(SkelfixError, ValueError):
    """No reader or writer matches the file or format name."""


class FormatError(SkelfixError, ValueError):
    """The content of a file does not follow its format.

    Attributes name the place: ``path``, 1-based ``line`` (when known), 0-based ``frame`` (when
    known), and what was ``expected`` and ``found``.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str = "<input>",
        line: int | None = None,
        frame: int | None = None,
        expected: str | None = None,
        found: str | None = None,
        parameter: str | None = None,
    ) -> None:
        self.path = path
        self.line = line
        self.frame = frame
        self.expected = expected
        self.found = found
        self.reason = message
        super().__init__(self._compose(), parameter=parameter)

    def _compose(self) -> str:
        where = self.path
        if self.line is not None:
            where += f":{self.line}"
        parts = [f"{where}: {self.reason}"]
        if self.frame is not None:
            parts.append(f"frame {self.frame}")
        if self.expected is not None:
            parts.append(f"expected {self.expected}")
        if self.found is not None:
            found = self.found if len(self.found) <= 60 else self.found[:57] + "..."
            parts.append(f"found {found!r}")
        return "; ".join(parts)


class TruncatedFileError(FormatError):
    """The file ends before its content is complete.

    ``partial`` is the recording of every frame read completely before the break (``None`` when
    not even one frame was complete); ``frame`` is the 0-based index of the frame that broke.
    """

    def __init__(self, message: str, *, partial: Recording | None = None, **kw: object) -> None:
        self.partial = partial
        super().__init__(message, **kw)  # type: ignore[arg-type]
