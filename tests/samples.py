"""Small valid files of every readable format, made here (seeded), for parser tests."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from skelfix.formats.kinect_csv import write_kinect_csv
from skelfix.formats.ntu import write_ntu
from skelfix.formats.table import write_table
from skelfix.synth.waving import waving

TINY_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT LeftUpLeg
  {
    OFFSET 1 -1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -4 0
      CHANNELS 3 Xrotation Yrotation Zrotation
      End Site
      {
        OFFSET 0 -4 0
      }
    }
  }
  JOINT RightUpLeg
  {
    OFFSET -1 -1 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -4 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0083333
0 10 0 0 0 0 0 0 0 0 0 0 0 0 0
1 10 0 0 90 0 90 0 0 0 0 0 0 0 0
2 10 0 90 0 0 0 0 0 45 0 0 0 0 0
"""


def _writer_text(fn: object) -> str:
    buf = io.StringIO()
    fn(waving(seconds=0.3, seed=3), buf)  # type: ignore[operator]
    return buf.getvalue()


def make_samples(folder: Path) -> dict[str, Path]:
    """Write one small valid file per format into ``folder``; format name → path."""
    rng = np.random.default_rng(7)
    out: dict[str, Path] = {}

    def put(name: str, fmt: str, text: str) -> None:
        p = folder / name
        p.write_text(text)
        out[fmt] = p

    put("sample.csv", "skelfix-csv", _writer_text(write_table))
    put("sample_kinect.csv", "kinect-csv", _writer_text(write_kinect_csv))
    put("sample.skeleton", "ntu", _writer_text(write_ntu))
    put("sample.bvh", "bvh", TINY_BVH)
    rows = [
        " ".join([str(10 + 3 * k)] + [f"{v:.6f}" for v in rng.normal(size=60) + 2])
        for k in range(4)
    ]
    put("joints_s01_e01.txt", "utkinect", "\n".join(rows) + "\n")
    msr = [f"{x:.6f} {y:.6f} {z:.6f} {c:.6f}" for x, y, z, c in rng.random((40, 4))]
    put("a01_s01_e01_skeleton3D.txt", "msr-action3d", "\n".join(msr) + "\n")
    for kind, cols in (("kinect", 66), ("vicon", 117)):
        sub = folder / kind
        sub.mkdir(exist_ok=True)
        for part in ("positions", "angles"):
            table = rng.normal(size=(3, cols)) * 10
            text = "\n".join(",".join(f"{v:.6f}" for v in row) for row in table) + "\n"
            (sub / f"m01_s01_e01_{part}.txt").write_text(text)
        out[f"uiprmd-{kind}"] = sub / "m01_s01_e01_positions.txt"
    return out
