"""Write a small example room scan as a PLY point cloud (floor, two walls, a table), in the
room frame of ``skelfix serve`` (metres, floor at y = 0, the camera at the origin looking +Z).
Usage: python scripts/make-room-ply.py OUT.ply"""

import sys

import numpy as np

rng = np.random.default_rng(0)
parts = []
floor = np.column_stack([rng.uniform(-2.5, 2.5, 20000), np.zeros(20000), rng.uniform(0, 5, 20000)])
back = np.column_stack([rng.uniform(-2.5, 2.5, 12000), rng.uniform(0, 2.6, 12000), np.full(12000, 5.0)])
side = np.column_stack([np.full(8000, -2.5), rng.uniform(0, 2.6, 8000), rng.uniform(0, 5, 8000)])
table = np.column_stack([rng.uniform(1.2, 2.0, 3000), np.full(3000, 0.75), rng.uniform(3.0, 3.8, 3000)])
colours = [(120, 110, 100), (170, 175, 185), (150, 160, 170), (140, 90, 50)]
with open(sys.argv[1], "w") as f:
    pts = [floor, back, side, table]
    n = sum(len(p) for p in pts)
    f.write(f"ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
            "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
            "end_header\n")
    for p, c in zip(pts, colours):
        for x, y, z in p:
            f.write(f"{x:.3f} {y:.3f} {z:.3f} {c[0]} {c[1]} {c[2]}\n")
