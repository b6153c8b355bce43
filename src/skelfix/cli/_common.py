"""What several subcommands share: reading options and the default data folder."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ConfigError, MissingExtraError
from ..formats import ReadOptions
from ..model.skeleton import topology_by_name
from ..scene.room import FloorOptions

if TYPE_CHECKING:
    Subparsers = argparse._SubParsersAction[argparse.ArgumentParser]
else:
    Subparsers = argparse._SubParsersAction

__all__ = [
    "DEFAULT_DATA",
    "OneLineParser",
    "Subparsers",
    "add_floor_args",
    "add_pose_args",
    "add_read_args",
    "floor_options",
    "fov_deg",
    "fraction",
    "need",
    "person_height",
    "port",
    "pose_settings",
    "rate_hz",
    "read_options",
    "seconds",
    "speed",
]

DEFAULT_DATA = Path("..") / "shared" / "data"


def read_options(args: argparse.Namespace) -> ReadOptions:
    topo = topology_by_name(args.topology) if getattr(args, "topology", None) else None
    return ReadOptions(bvh_unit_m=getattr(args, "bvh_unit", None), topology=topo)


def add_read_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--partial",
        action="store_true",
        help="on a truncated file keep the frames read before the break",
    )
    p.add_argument(
        "--bvh-unit",
        type=float,
        default=None,
        metavar="M",
        help="metres per BVH unit (default: CMU ASF unit, 0.05644)",
    )
    p.add_argument("--topology", default=None, help="topology of a skelfix CSV when ambiguous")


def add_floor_args(p: argparse.ArgumentParser) -> None:
    """``--floor``, ``--camera-height``, ``--tilt``: the floor set by hand (else fitted)."""
    p.add_argument("--floor", default=None, metavar="A,B,C,D",
                   help="the floor plane in camera space, as Kinect's FloorClipPlane "
                        "(up normal, camera height in m)")  # fmt: skip
    p.add_argument("--camera-height", type=float, default=None, metavar="M",
                   help="the camera's height above the floor (m); the tilt is fitted")  # fmt: skip
    p.add_argument("--tilt", type=float, default=None, metavar="DEG",
                   help="the camera's downward tilt (degrees); the height is fitted")  # fmt: skip


def floor_options(args: argparse.Namespace) -> FloorOptions:
    """The floor options as :class:`skelfix.scene.room.FloorEstimator` keywords (checked there)."""
    out: FloorOptions = {}
    if args.floor is not None:
        try:
            a, b, c, d = (float(v) for v in args.floor.split(","))
        except ValueError:
            raise ConfigError(f"--floor takes A,B,C,D (four numbers), got {args.floor!r}") from None
        out["plane"] = (a, b, c, d)
    if args.camera_height is not None:
        out["height_m"] = args.camera_height
    if args.tilt is not None:
        out["tilt_deg"] = args.tilt
    if out:  # checked now, so that a bad value is one line before anything starts
        from ..scene.room import FloorEstimator

        FloorEstimator(**out)
    return out


def _number(text: str, what: str, ok: Callable[[float], bool]) -> float:
    """``text`` as a finite number for which ``ok`` holds; else an argparse error saying
    ``what`` the option takes."""
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and ok(v)):
        raise argparse.ArgumentTypeError(f"{what}, got {text!r}")
    return v


def rate_hz(text: str) -> float:
    """A frame rate: a number of Hz from 1 to 1000."""
    return _number(text, "a rate in Hz from 1 to 1000", lambda v: 1 <= v <= 1000)


def speed(text: str) -> float:
    """Times real time: 0 (as fast as possible) or more."""
    return _number(text, "a speed >= 0 (times real time; 0: as fast as possible)", lambda v: v >= 0)


def port(text: str) -> int:
    """A TCP/UDP port, 1 to 65535."""
    v = _number(text, "a port from 1 to 65535", lambda v: v.is_integer() and 1 <= v <= 65535)
    return int(v)


def seconds(text: str) -> float:
    """A positive duration in seconds."""
    return _number(text, "a positive number of seconds", lambda v: v > 0)


_UNITS = {"s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0}


def duration(text: str) -> float:
    """A positive duration: seconds, or a number with ``s``, ``m``, ``h`` or ``d`` (``24h``)."""
    t = text.strip().lower()
    scale = _UNITS.get(t[-1:])
    try:
        value = _number(t[:-1] if scale else t, "", lambda v: v > 0)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"a duration such as 90s, 30m, 24h or 7d, got {text!r}"
        ) from None
    return value * (scale or 1.0)


def since(text: str) -> datetime | None:
    """Where a replay starts: ``start`` (None), that long ago (``10m``, ``2h``) or an ISO-8601
    time (UTC when it gives no offset)."""
    t = text.strip()
    if t.lower() == "start":
        return None
    try:
        return datetime.now(UTC) - timedelta(seconds=duration(t))
    except argparse.ArgumentTypeError:
        pass
    try:
        when = datetime.fromisoformat(t)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"'start', a time ago (10m, 2h) or an ISO-8601 time (2026-12-16T18:00), got {text!r}"
        ) from None
    return when if when.tzinfo else when.replace(tzinfo=UTC)


def megabytes(text: str) -> int:
    """A size in MB: a whole number from 1."""
    return int(_number(text, "a whole number of MB from 1", lambda v: v.is_integer() and v >= 1))


def person_height(text: str) -> float:
    """A person's height: 0.5 to 2.5 m."""
    return _number(text, "a height in metres from 0.5 to 2.5", lambda v: 0.5 <= v <= 2.5)


def need(module: str, extra: str, what: str) -> None:
    """A one-line error naming the extra to install when an optional dependency is missing."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise MissingExtraError(
            f"{what} needs {module}: pip install 'skelfix[{extra}]' (or 'skelfix[all]')"
        )


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line, ``skelfix COMMAND: error: ...``, exit code 2."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def fov_deg(text: str) -> float:
    """A camera's horizontal field of view: 20 to 150 degrees."""
    return _number(text, "a field of view in degrees from 20 to 150", lambda v: 20 <= v <= 150)


def fraction(text: str) -> float:
    """A number from 0 to 1."""
    return _number(text, "a number from 0 to 1", lambda v: 0 <= v <= 1)


def add_pose_args(p: argparse.ArgumentParser) -> None:
    """The MediaPipe camera model and the visibility → tracking-state thresholds."""
    p.add_argument("--fov", type=fov_deg, default=65.0, metavar="DEG",
                   help="the camera's horizontal field of view (default 65)")  # fmt: skip
    p.add_argument("--tracked-visibility", type=fraction, default=0.75, metavar="V",
                   help="visibility from which a joint is Tracked (default 0.75)")  # fmt: skip
    p.add_argument("--inferred-visibility", type=fraction, default=0.35, metavar="V",
                   help="from which it is Inferred; below: NotTracked (default 0.35)")  # fmt: skip


def pose_settings(args: argparse.Namespace) -> Any:
    """:class:`skelfix.sources.mediapipe_pose.PoseSettings` from :func:`add_pose_args`."""
    from ..sources.mediapipe_pose import PoseSettings

    return PoseSettings(
        fov_deg=args.fov,
        tracked_visibility=args.tracked_visibility,
        inferred_visibility=args.inferred_visibility,
    )


def counted(n: int, word: str) -> str:
    """``n`` and ``word``, plural unless ``n`` is 1: ``1 frame``, ``2 frames``, ``0 bodies``."""
    if n == 1:
        return f"1 {word}"
    return f"{n} {word[:-1] + 'ies' if word.endswith('y') else word + 's'}"


def same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def check_output_file(out: Path, inputs: list[Path], what: str = "output") -> None:
    """Before any work: the output's folder exists and the output is none of the inputs."""
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise ConfigError(f"cannot write {out}: no such folder {folder}", parameter=what)
    if out.is_dir():
        raise ConfigError(f"the {what} {out} is a folder; give a file name", parameter=what)
    for src in inputs:
        if same_file(out, src):
            raise ConfigError(f"the {what} {out} is the input: it would be replaced; write "
                              "the result to another file", parameter=what)  # fmt: skip


def add_body_arg(p: argparse.ArgumentParser) -> None:
    """``--body FILE``: start from a person's lengths learned in an earlier session."""
    p.add_argument("--body", dest="body_file", default=None, metavar="FILE",
                   help="a person's bone lengths from an earlier session (clean --save-body, "
                        "the viewer's /body): bodies that are them start from those")  # fmt: skip


def known_body(args: argparse.Namespace) -> Any:
    """The :class:`~skelfix.model.person.KnownBody` of ``--body FILE``, or ``None``."""
    if getattr(args, "body_file", None) is None:
        return None
    from ..formats.body import read_body

    return read_body(args.body_file)
