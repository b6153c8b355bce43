"""What several subcommands share: reading options and the default data folder."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ..formats import ReadOptions
from ..skeleton import topology_by_name

if TYPE_CHECKING:
    Subparsers = argparse._SubParsersAction[argparse.ArgumentParser]
else:
    Subparsers = argparse._SubParsersAction

__all__ = ["DEFAULT_DATA", "Subparsers", "add_read_args", "read_options"]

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
