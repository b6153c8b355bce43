"""Checks a method, built from its spec by the registry, against its golden file.

``python -m tests.golden.check`` checks every golden file and prints one line each; the test
suite runs it in process (compiled kernels) and in a subprocess under ``SKELFIX_NO_JIT=1``
(the same kernels interpreted).
"""

from __future__ import annotations

import numpy as np

from skelfix.methods import COMPILED, make_method
from skelfix.model.skeleton import KINECT_V2

from .make import GOLDEN, HERE, run


def check(name: str) -> None:
    """Raises ``AssertionError`` naming the frame where method ``name`` leaves its golden file."""
    inp = np.load(HERE / "input.npz")
    want = np.load(HERE / f"{name}.npz")
    spec = str(want["spec"])
    got = run(make_method(spec, KINECT_V2), inp["times"], inp["positions"], inp["states"])
    for f in range(len(inp["times"])):
        np.testing.assert_allclose(
            got["positions"][f], want["positions"][f], atol=1e-9, rtol=0, equal_nan=True,
            err_msg=f"{spec}: positions of frame {f}",
        )  # fmt: skip
        np.testing.assert_array_equal(
            got["provenance"][f], want["provenance"][f], err_msg=f"{spec}: provenance of frame {f}"
        )
    np.testing.assert_allclose(got["sample"], want["sample"], atol=1e-9, equal_nan=True)


def main() -> None:
    for name in GOLDEN:
        check(name)
        print(f"{name}: matches its golden file ({'compiled' if COMPILED else 'interpreted'})")


if __name__ == "__main__":
    main()
