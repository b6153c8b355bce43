"""The ``skelfix`` command line.

Every command exits 0 on success, 2 with a one-line ``skelfix: error: ...`` message on bad input
or usage (never a traceback), and 130 when interrupted. Each subcommand's options and action sit
together in :mod:`.files`, :mod:`.simulation` or :mod:`.live`.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import SkelfixError
from . import camera, files, live, simulation
from ._common import OneLineParser, Subparsers
from .files import info_dict

__all__ = ["build_parser", "info_dict", "main"]


class _Format(logging.Formatter):
    """``skelfix: message`` for information, ``skelfix: warning: message`` above."""

    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage()
        if record.exc_info:
            text = f"{text}\n{self.formatException(record.exc_info)}"
        if record.levelno >= logging.WARNING:
            return f"skelfix: {record.levelname.lower()}: {text}"
        return f"skelfix: {text}"


def _log_to_stderr(verbose: bool) -> None:
    """The library logs; the command line shows its information and warnings on stderr."""
    root = logging.getLogger()
    if not root.handlers:  # as logging.basicConfig: a host that set up logging keeps its own
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_Format())
        root.addHandler(handler)
        root.setLevel(logging.WARNING)
    logging.getLogger("skelfix").setLevel(logging.DEBUG if verbose else logging.INFO)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="skelfix",
        description="Clean, steady skeletons from a single depth camera, live and offline.",
    )
    parser.add_argument("--version", action="version", version=f"skelfix {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub: Subparsers = parser.add_subparsers(
        dest="command", metavar="COMMAND", parser_class=OneLineParser
    )
    sub.required = True
    for add in (
        *files.COMMANDS,
        *simulation.COMMANDS,
        *live.COMMANDS,
        *camera.COMMANDS,
        files.add_example,
    ):
        add(sub)
    return parser


#: the optional dependencies and the extra that brings each (pyproject.toml)
OPTIONAL_MODULES = {
    "aiohttp": "server", "cryptography": "server", "pythonosc": "vr", "matplotlib": "figures",
    "mediapipe": "camera", "cv2": "camera", "distributed": "scale", "dask": "scale",
    "nats": "scale",
}  # fmt: skip

#: the command line's option for each library parameter an error can name
FLAGS = {
    "body": "--body",
    "fmt": "--from; info: --format",
    "listen": "--listen",
    "method": "--method",
    "output": "-o",
    "rate": "--rate",
    "record": "--record",
    "report": "--report",
    "save_body": "--save-body",
    "tilt_deg": "--tilt",
    "to": "--to",
    "vmc": "--vmc",
    "vmt": "--vmt",
    "vrchat": "--vrchat",
}


def _os_words(e: OSError) -> str:
    """An error of the system in words: ``/root: is a directory``, not ``[Errno 21] Is a
    directory: '/root'`` (the message of an OSError raised here with words of its own kept)."""
    if e.strerror is None:
        return str(e)
    what = e.strerror[:1].lower() + e.strerror[1:]
    if e.filename is None:
        return what
    return f"{e.filename}: {what}" + (f" (and {e.filename2})" if e.filename2 else "")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version, or a usage error (already printed, one line)
        return e.code if isinstance(e.code, int) else 2
    _log_to_stderr(args.verbose)
    try:
        code: int = args.func(args)
        return code
    except (SkelfixError, OSError) as e:  # anything else is a bug: its traceback shows
        text = _os_words(e) if isinstance(e, OSError) else str(e)
        msg = text.splitlines()[0] if text else type(e).__name__
        flag = FLAGS.get(getattr(e, "parameter", None) or "")
        print(f"skelfix: error: {msg}" + (f" ({flag})" if flag else ""), file=sys.stderr)
        return 2
    except ModuleNotFoundError as e:
        extra = OPTIONAL_MODULES.get((e.name or "").split(".")[0])
        if extra is None:
            raise  # not an optional dependency: a bug, its traceback shows
        print(
            f"skelfix: error: {args.command if 'command' in args else 'this'} needs {e.name}: "
            f"pip install 'skelfix[{extra}]' (or 'skelfix[all]')",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
