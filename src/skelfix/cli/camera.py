"""``skelfix capture``: a webcam or a video through MediaPipe Pose into a recording."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import ConfigError
from ._common import (
    Subparsers,
    add_pose_args,
    check_output_file,
    counted,
    need,
    pose_settings,
    seconds,
)

__all__ = ["COMMANDS"]


def add_capture(sub: Subparsers) -> None:
    p = sub.add_parser(
        "capture", help="record a webcam or a video through MediaPipe Pose",
        description="Pose-estimate a webcam (live, until Ctrl-C or --seconds) or every frame of "
        "a video file with MediaPipe Pose, and write the bodies as Kinect v2 joints in camera "
        "space (pip install 'skelfix[camera]').",
    )  # fmt: skip
    p.add_argument("kind", choices=("webcam", "video"))
    p.add_argument("file", nargs="?", default=None, help="the video file (capture video)")
    p.add_argument("-o", "--output", default=None, metavar="FILE",
                   help="where to write the take (.csv, .skeleton, .bvh)")  # fmt: skip
    p.add_argument("--device", type=int, default=0, metavar="N", help="webcam device number")
    p.add_argument("--seconds", type=seconds, default=None, metavar="S",
                   help="stop a webcam capture after S seconds (default: Ctrl-C)")  # fmt: skip
    add_pose_args(p)
    p.set_defaults(func=_cmd_capture)


def _cmd_capture(args: argparse.Namespace) -> int:
    from ..formats import write, writer_for

    if args.output:  # before anything else: a take with nowhere to go is lost
        check_output_file(Path(args.output), [Path(args.file)] if args.file else [])
        writer_for(args.output)
    need("mediapipe", "camera", "skelfix capture")
    need("cv2", "camera", "skelfix capture")
    from ..sources.camera import capture_recording, parse_camera, video_frames, webcam_frames

    settings = pose_settings(args)
    if args.kind == "video":
        if args.file is None:
            raise ConfigError("capture video needs the video FILE")
        spec = parse_camera(f"video:{args.file}")
        assert spec.path is not None
        frames = video_frames(spec.path)
    else:
        if args.file is not None:
            raise ConfigError("capture webcam takes no file (the device is --device N)")
        spec = parse_camera(f"webcam:{args.device}")
        frames = webcam_frames(args.device, args.seconds)
    t0 = time.monotonic()
    last = [t0]

    def progress(n: int, body: object) -> None:
        now = time.monotonic()
        if sys.stderr.isatty() and now - last[0] > 0.5:
            last[0] = now
            sys.stderr.write(f"\r{spec.name}: {n} frames, {n / (now - t0):.1f}/s, "
                             f"body {'found' if body is not None else 'none'}   ")  # fmt: skip

    rec = capture_recording(frames, settings, spec.name, on_frame=progress)
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    found = int(rec.bodies[0].present.sum())
    took = time.monotonic() - t0
    line = f"{counted(rec.n_frames, 'frame')} in {took:.1f} s, a body in {found}"
    if args.output:
        fmt = write(rec, args.output)
        line += f"; wrote {args.output} ({fmt})"
    print(line)
    return 0


COMMANDS = (add_capture,)
