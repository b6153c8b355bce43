"""Live subcommands: ``serve``, ``demo``, ``send``, ``stream`` (and the options they share)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..address import parse_address
from ..errors import ConfigError
from ..methods import parse_method
from ..synth.performer import MOTIONS
from ._common import (
    Subparsers,
    add_body_arg,
    add_floor_args,
    add_pose_args,
    counted,
    duration,
    floor_options,
    known_body,
    megabytes,
    need,
    person_height,
    port,
    pose_settings,
    rate_hz,
    seconds,
    since,
    speed,
)

__all__ = ["COMMANDS"]


def _add_http_args(p: argparse.ArgumentParser, default_port: int, max_connections: int) -> None:
    """Where a viewer-serving command listens, and its guard (``serve``, ``demo``, ``relay``)."""
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default: local)")
    p.add_argument("--port", type=port, default=default_port,
                   help=f"HTTP(S) port (default {default_port})")  # fmt: skip
    p.add_argument("--max-connections", type=int, default=max_connections, metavar="N",
                   help=f"open connections at most (default {max_connections})")  # fmt: skip
    p.add_argument("--peer-rate", type=int, default=50, metavar="N",
                   help="new connections one address may open a second (default 50)")  # fmt: skip
    p.add_argument("--header-timeout", type=seconds, default=10.0, metavar="S",
                   help="close a connection without a whole request in S s")  # fmt: skip
    p.add_argument("--floor-from", action="append", default=None, metavar="HOST",
                   help="take the floor and up hints of this bridge's datagrams (a host or "
                        "host:port; repeatable); any other sender's are refused")  # fmt: skip
    p.add_argument("--calibration", default=None, metavar="FILE",
                   help="keep the headset calibration in FILE (one per camera): used at start "
                        "if it exists, rewritten at each new lock")  # fmt: skip
    p.add_argument("--allow-method-specs", action="store_true",
                   help="let a viewer switch to any method spec with settings, not only the "
                        "named methods and presets")  # fmt: skip
    p.add_argument("--allow-origin", action="append", default=None, metavar="URL",
                   help="let pages from this origin (scheme://host[:port]) use /ws and /ingest "
                        "(default: the viewer's own origin only); repeatable")  # fmt: skip


def _add_serve_args(p: argparse.ArgumentParser) -> None:
    _add_http_args(p, 8765, 256)
    p.add_argument(
        "--simulate",
        default=None,
        metavar="MOTION",
        help=f"built-in performer seen by a simulated Kinect ({', '.join(MOTIONS)})",
    )
    p.add_argument("--replay", default=None, metavar="FILE", help="replay a recording")
    p.add_argument("--camera", default=None, metavar="webcam[:N]|video:FILE",
                   help="a live camera through MediaPipe Pose (skelfix[camera])")  # fmt: skip
    p.add_argument("--loop", action="store_true", help="replay forever")
    p.add_argument("--listen", default=None, metavar="udp://HOST:PORT", help="UDP ingest")
    p.add_argument("--no-source", action="store_true", help="ingest only (no built-in source)")
    p.add_argument("--method", default="skelfix", help="clean-up method (see 'skelfix methods')")
    add_body_arg(p)
    p.add_argument("--room", default=None, metavar="FILE", help="room model: .glb/.gltf/.ply")
    p.add_argument("--https", action="store_true", help="HTTPS with a self-signed certificate")
    p.add_argument(
        "--record",
        default=None,
        metavar="FILE",
        help="write FILE.raw.csv and FILE.clean.csv as frames pass",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated take")
    add_pose_args(p)
    p.add_argument("--nats", default=None, metavar="nats://HOST:4222",
                   help="also publish the room on NATS, for relays (skelfix[scale])")  # fmt: skip
    p.add_argument("--room-name", default="default", metavar="NAME",
                   help="the room's name on NATS (subjects skelfix.NAME.*)")  # fmt: skip
    p.add_argument("--nats-record", action="store_true",
                   help="also record the room in JetStream (stream SKELFIX_NAME), for "
                        "'skelfix relay --replay'")  # fmt: skip
    p.add_argument("--nats-keep", type=duration, default=86400.0, metavar="DURATION",
                   help="how long the recording keeps frames (default 24h)")  # fmt: skip
    p.add_argument("--nats-max-mb", type=megabytes, default=2048, metavar="MB",
                   help="the recording's size limit, oldest out first (default 2048)")  # fmt: skip
    p.add_argument("--vr-rate", type=rate_hz, default=None, metavar="HZ",
                   help="send --vmc/--vrchat/--vmt at this rate (the headset's: 72, 90, 120), "
                        "the method's prediction between camera frames")  # fmt: skip
    _add_vr_args(p)
    add_floor_args(p)


def _add_vr_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--vmc",
        default=None,
        metavar="udp://HOST:39539",
        help="send VMC protocol (EVMC4U in Unity, VMC4B in Blender)",
    )
    p.add_argument("--vrchat", default=None, metavar="udp://HOST:9000", help="VRChat OSC trackers")
    p.add_argument(
        "--trackers", default=None, help="VRChat trackers, comma-separated (default: all eight)"
    )
    p.add_argument(
        "--user-height",
        type=person_height,
        default=None,
        metavar="M",
        help="your real height, to scale VRChat trackers",
    )
    p.add_argument(
        "--vmt",
        default=None,
        metavar="udp://HOST:39570",
        help="Virtual Motion Tracker (SteamVR trackers)",
    )


def _udp_address(text: str | None) -> tuple[str, int] | None:
    if text is None:
        return None
    a = parse_address(text, ("udp",), parameter="listen")
    return a.host, a.port


def _vr_sinks(args: argparse.Namespace) -> list[Any]:
    if args.vmc or args.vrchat or args.vmt:
        need("pythonosc", "vr", "--vmc, --vrchat and --vmt")
    from ..sinks.vr import TRACKERS, VmcSender, VmtSender, VrchatSender, udp_target

    sinks: list[Any] = []
    if args.vmc:
        sinks.append(VmcSender(udp_target(args.vmc, 39539, "vmc")))
    if args.vrchat:
        trackers = args.trackers.split(",") if args.trackers else list(TRACKERS)
        sinks.append(
            VrchatSender(
                udp_target(args.vrchat, 9000, "vrchat"),
                trackers,
                user_height_m=args.user_height,
            )
        )
    if args.vmt:
        sinks.append(VmtSender(udp_target(args.vmt, 39570, "vmt")))
    return sinks


def _serve_options(args: argparse.Namespace, simulate_default: str | None) -> Any:
    need("aiohttp", "server", f"skelfix {getattr(args, 'command', None) or 'serve'}")
    from ..server.app import ServeOptions

    source = (
        args.simulate
        if args.simulate
        else (None if args.replay or args.camera or args.no_source else simulate_default)
    )
    if source is not None and source not in MOTIONS:
        raise ConfigError(f"--simulate takes one of {', '.join(MOTIONS)}, got {source!r}")
    need("aiohttp", "server", "skelfix serve")
    if args.max_connections < 1:
        raise ConfigError(f"--max-connections takes a number >= 1, got {args.max_connections}")
    if args.record:
        stem = Path(args.record).with_suffix("")
        for made in (Path(f"{stem}.raw.csv"), Path(f"{stem}.clean.csv")):
            if made.exists():  # an earlier recording: never truncated
                raise ConfigError(f"{made} exists: --record would replace it; choose another "
                                  "name or move it", parameter="record")  # fmt: skip
        if not (stem.parent if str(stem.parent) else Path(".")).is_dir():
            raise ConfigError(f"cannot write {stem}.raw.csv: no such folder {stem.parent}",
                              parameter="record")  # fmt: skip
    if args.peer_rate < 1:
        raise ConfigError(f"--peer-rate takes a number >= 1, got {args.peer_rate}")
    if sum(bool(x) for x in (args.simulate, args.replay, args.camera)) > 1:
        raise ConfigError("--simulate, --replay and --camera are each a source: give one")
    camera = None
    if args.camera:
        from ..sources.camera import parse_camera

        camera = parse_camera(args.camera)
        need("mediapipe", "camera", "--camera")
        need("cv2", "camera", "--camera")
    parse_method(args.method)
    from ..server.nats_link import check_room

    if args.nats:
        need("nats", "scale", "--nats")
        if not args.nats.startswith(("nats://", "tls://")):
            raise ConfigError(f"--nats takes nats://HOST:PORT, got {args.nats!r}")
    elif args.nats_record:
        raise ConfigError("--nats-record records the room published with --nats URL: give it")
    for path in (args.replay, args.room):
        if path is not None and not Path(path).is_file():
            raise ConfigError(f"no such file: {path}")
    if args.calibration is not None and not Path(args.calibration).parent.is_dir():
        raise ConfigError(f"--calibration {args.calibration}: no such folder")
    if args.room and Path(args.room).suffix.lower() not in (".glb", ".gltf", ".ply"):
        raise ConfigError(f"--room takes a .glb, .gltf or .ply model, got {args.room}")
    return ServeOptions(
        host=args.host, port=args.port, simulate=source,
        replay=Path(args.replay) if args.replay else None, loop=args.loop,
        listen_udp=_udp_address(args.listen), method=args.method,
        room=Path(args.room) if args.room else None, https=args.https,
        record=Path(args.record) if args.record else None, seed=args.seed,
        sinks=_vr_sinks(args), floor=floor_options(args), vr_rate_hz=args.vr_rate,
        allow_origins=args.allow_origin, max_connections=args.max_connections,
        allow_method_specs=args.allow_method_specs, floor_from=args.floor_from,
        peer_connections_per_s=args.peer_rate,
        calibration=Path(args.calibration) if args.calibration else None,
        header_timeout_s=args.header_timeout, camera=camera, pose=pose_settings(args),
        nats_url=args.nats, nats_room=check_room(args.room_name, "--room-name"),
        nats_record=(args.nats_keep, args.nats_max_mb << 20) if args.nats_record else None,
        body=known_body(args),
    )  # fmt: skip


def add_serve(sub: Subparsers) -> None:
    p = sub.add_parser(
        "serve", help="the live service: sources in, viewer and feeds out",
        description="Serve the browser/WebXR viewer and the live feeds: a simulated performer "
        "(default), a replayed recording, or frames from capture bridges (--listen, /ingest), "
        "cleaned live and sent to viewers and VR engines.",
    )  # fmt: skip
    _add_serve_args(p)
    p.set_defaults(func=_cmd_serve)


def _cmd_serve(args: argparse.Namespace) -> int:
    opts = _serve_options(args, "walk-circle")  # names a missing extra before any import
    from ..server.app import serve

    serve(opts)
    return 0


def add_demo(sub: Subparsers) -> None:
    p = sub.add_parser("demo", help="serve a simulated performer and open the viewer")
    _add_serve_args(p)
    p.set_defaults(func=_cmd_demo)


def _cmd_demo(args: argparse.Namespace) -> int:
    import os
    import threading
    import webbrowser

    opts = _serve_options(args, "walk-circle")  # names a missing extra before any import
    from ..server.app import serve

    url = f"{'https' if opts.https else 'http'}://{opts.host}:{opts.port}/"
    if (
        os.environ.get("DISPLAY")
        or os.environ.get("WAYLAND_DISPLAY")
        or sys.platform in ("darwin", "win32")
    ):
        threading.Timer(1.0, webbrowser.open, [url]).start()
    else:
        print(
            f"no display here: open {url} in a browser (on this machine, or through a port forward)"
        )
    serve(opts)
    return 0


def add_send(sub: Subparsers) -> None:
    p = sub.add_parser(
        "send", help="replay a recording, or bridge a Kinect, into a running 'skelfix serve'",
        description="Send frames to 'skelfix serve' (--listen udp://..., or its /ingest "
        "WebSocket): a recording's, or live from a Kinect v2 (--from kinect2: Windows, Kinect "
        "SDK 2.0, pykinect2) or an Azure Kinect / Orbbec Femto (--from azure: Body Tracking "
        "SDK, pykinect_azure) on this machine.",
    )  # fmt: skip
    p.add_argument("file", nargs="?", default=None, help="the recording (or give --from)")
    p.add_argument("--from", dest="bridge", choices=("kinect2", "azure"), default=None,
                   help="bridge a camera on this machine instead of a file")  # fmt: skip
    p.add_argument("--seconds", type=seconds, default=None, metavar="S",
                   help="stop a bridge after S seconds (default: Ctrl-C)")  # fmt: skip
    p.add_argument("--to", required=True, metavar="udp://HOST:PORT|ws://HOST:PORT/ingest")
    p.add_argument("--speed", type=speed, default=1.0, help="times real time; 0 = flat out")
    p.add_argument("--loop", action="store_true")
    p.set_defaults(func=_cmd_send)


def _cmd_send(args: argparse.Namespace) -> int:
    from ..sources.bridges.send import send

    if args.bridge is not None:
        if args.file is not None:
            raise ConfigError("give a recording or --from, not both")
        from ..sources.bridges import azure, kinect2

        bridge = kinect2.run_bridge if args.bridge == "kinect2" else azure.run_bridge
        n = bridge(args.to, seconds=args.seconds)
        print(f"sent {counted(n, 'frame')} from the {args.bridge} camera to {args.to}")
        return 0
    if args.file is None:
        raise ConfigError("send needs a recording FILE, or --from kinect2|azure")
    udp = parse_address(args.to, ("udp", "ws", "wss"), parameter="to").scheme == "udp"
    if not udp:
        need("aiohttp", "server", "skelfix send over a WebSocket")
    n = send(Path(args.file), args.to, speed=args.speed, loop=args.loop)
    if udp:
        print(f"sent {counted(n, 'frame')} to {args.to} (UDP cannot confirm that anything "
              "received them)")  # fmt: skip
    else:
        print(f"sent {counted(n, 'frame')} to {args.to}")
    return 0


def add_stream(sub: Subparsers) -> None:
    p = sub.add_parser("stream", help="send a recording, cleaned, to VR engines (VMC, VRChat, VMT)")
    p.add_argument("file")
    p.add_argument("--method", default="skelfix")
    add_body_arg(p)
    p.add_argument("--rate", type=rate_hz, default=None, metavar="HZ", help="output rate")
    p.add_argument("--speed", type=speed, default=1.0, help="times real time; 0 = flat out")
    p.add_argument("--loop", action="store_true")
    _add_vr_args(p)
    add_floor_args(p)
    p.set_defaults(func=_cmd_stream)


def _cmd_stream(args: argparse.Namespace) -> int:
    need("pythonosc", "vr", "skelfix stream")
    from ..sinks.stream import stream

    sinks = _vr_sinks(args)
    if not sinks:
        raise ConfigError("stream needs at least one of --vmc, --vrchat, --vmt")
    from ..scene.room import FloorEstimator

    n = stream(
        Path(args.file),
        sinks,
        method=args.method,
        rate_hz=args.rate,
        speed=args.speed,
        loop=args.loop,
        floor=FloorEstimator(capacity=1 << 20, **floor_options(args)),
        body=known_body(args),
    )
    largest = max(s.udp.largest for s in sinks)
    sent = sum(s.udp.sent for s in sinks)
    if n and not sent:
        raise OSError(f"streamed {n} frames but no datagram could be sent (see the warnings)")
    print(f"streamed {counted(n, 'frame')} ({sent} datagrams, the largest {largest} bytes; "
          "UDP cannot confirm that anything received them)")  # fmt: skip
    return 0


def add_relay(sub: Subparsers) -> None:
    p = sub.add_parser(
        "relay", help="serve the viewer and feed of rooms published on NATS",
        description="Serve the browser/WebXR viewer and its WebSocket feed from rooms that "
        "'skelfix serve --nats URL --room-name NAME' publishes: viewers scale by adding "
        "relays (pip install 'skelfix[scale]').",
    )  # fmt: skip
    p.add_argument("--nats", required=True, metavar="nats://HOST:4222")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--room", default=None, metavar="NAME", help="one room (default: default)")
    which.add_argument("--rooms", default=None, metavar="'*'", help="every room ('*')")
    p.add_argument("--replay", nargs="?", const=None, default=False, type=since,
                   metavar="FROM", help="play the room's JetStream recording (serve "
                   "--nats-record) at its own pace instead of the live room, from FROM: "
                   "'start' (default), that long ago (10m, 2h) or an ISO-8601 time")  # fmt: skip
    _add_http_args(p, 8766, 1024)
    p.set_defaults(func=_cmd_relay)


def _cmd_relay(args: argparse.Namespace) -> int:
    need("aiohttp", "server", "skelfix relay")
    need("nats", "scale", "skelfix relay")
    from ..server.app import ServeOptions
    from ..server.nats_link import check_room
    from ..server.relay import Replay, relay

    if args.rooms is not None and args.rooms != "*":
        raise ConfigError(f"--rooms takes '*' (every room), got {args.rooms!r}; one: --room NAME")
    if not args.nats.startswith(("nats://", "tls://")):
        raise ConfigError(f"--nats takes nats://HOST:PORT, got {args.nats!r}")
    rooms = check_room(args.rooms or args.room or "default")
    replay = None if args.replay is False else Replay(args.replay)
    if replay is not None and rooms == "*":
        raise ConfigError("--replay plays one room's recording: give --room NAME")
    opts = ServeOptions(host=args.host, port=args.port, simulate=None, method="raw",
                        allow_origins=args.allow_origin, max_connections=args.max_connections,
                        header_timeout_s=args.header_timeout)  # fmt: skip
    relay(opts, args.nats, rooms, replay)
    return 0


COMMANDS = (add_serve, add_demo, add_send, add_stream, add_relay)
