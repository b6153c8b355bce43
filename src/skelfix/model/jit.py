"""How every method's kernel is compiled, and the integer codes kernels use.

Each method's rules are written once, as a scalar kernel (one body, one joint at a time) that
numba compiles on first use. ``SKELFIX_NO_JIT=1`` runs the very same functions as plain Python:
slow (milliseconds per body-frame), for debugging and for coverage. There is no other
implementation to keep in step.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt

from .recording import Provenance, State

#: a numpy array of any dtype and shape, in kernel signatures (shapes in the docstrings)
Arr = npt.NDArray[Any]

__all__ = [
    "COMPILED",
    "INDEX",
    "Arr",
    "jit",
    "jit_kernel",
    "jit_noalloc",
]

F = TypeVar("F", bound=Callable[..., Any])

#: the dtype of the tables of joint indices kernels read (parents, order, mirror twins, ...):
#: unsigned, since compiled code checks every signed index for a negative value (Python's
#: ``a[-1]``) at each read of an array. Measured side by side in one run (the same kernels
#: given signed and unsigned tables, best of 11): ``skelfix`` and ``paper`` each 7 % faster
#: offline; the NTU number scan, whose position is unsigned, 1.46 times. A table with a
#: sentinel (-1: none) stays signed.
INDEX = np.uintp

#: whether kernels are compiled (false only under ``SKELFIX_NO_JIT=1``)
COMPILED = not os.environ.get("SKELFIX_NO_JIT")


#: a line that makes a compiled function (the decorators of this module, or numba's own)
_COMPILED_HERE = re.compile(rb"^@(jit|jit_noalloc|jit_kernel|numba\.|njit)\b", re.MULTILINE)


def drop_stale_caches(root: Path) -> bool:
    """Delete numba's on-disk caches under the package ``root`` when any of its sources has
    changed since they were made; returns whether it did.

    numba checks a cached function against its own file only: after an edit to a helper in
    another file (``cv.py``, under the ``paper`` kernel) the caller's old machine code would
    go on running. A digest of the sources compiled code can depend on, kept beside the
    caches, catches that: every file of ``model/`` and ``methods/`` (the kernels, their helpers
    and the constants frozen into them, such as the settings' indices) and any other file that
    defines a compiled function (a jitted function calls only jitted ones). An edit elsewhere
    (the server, the command line, a bench) keeps the caches."""
    digest = hashlib.sha1()
    for p in sorted(root.rglob("*.py")):
        rel, data = p.relative_to(root), p.read_bytes()
        if rel.parts[0] in ("model", "methods") or _COMPILED_HERE.search(data):
            digest.update(rel.as_posix().encode() + b"\0" + data)
    stamp = root / "__pycache__" / "numba-sources.sha1"
    try:
        if stamp.is_file() and stamp.read_text() == digest.hexdigest():
            return False
        for f in root.rglob("__pycache__/*.nb[ic]"):
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only install: numba keeps its caches in the user's folder
        return False
    return True


def _say_when_compiling() -> None:
    """One line, the first time in a process that numba compiles one of skelfix's functions
    (a cache miss: the first run after an install or an edit), so that a minute of compiling is
    not a minute of silence. Loading from the cache says nothing."""
    from numba.core import event

    class _Once(event.Listener):
        said = False

        def on_start(self, ev: event.Event) -> None:
            fn = getattr(ev.data.get("dispatcher"), "py_func", None)
            if self.said or not getattr(fn, "__module__", "").startswith("skelfix"):
                return
            self.said = True
            line = ("compiling the kernels, first run only (up to a minute; later runs load "
                    "them from numba's cache)")  # fmt: skip
            log = logging.getLogger("skelfix")
            if log.hasHandlers():
                log.info(line)
            else:  # at import, before the command line (or the host) has set up logging
                print(f"skelfix: {line}", file=sys.stderr, flush=True)

        def on_end(self, ev: event.Event) -> None:
            pass

    event.register("numba:compile", _Once())  # type: ignore[no-untyped-call]


if COMPILED:
    import numba

    drop_stale_caches(Path(__file__).resolve().parents[1])
    _say_when_compiling()

    def jit(fn: F) -> F:
        """Compile ``fn`` with numba (cached on disk, releasing the GIL)."""
        return numba.njit(cache=True, nogil=True)(fn)  # type: ignore[return-value]

    def jit_noalloc(fn: F) -> F:
        """Compile a kernel or helper that reads and writes the arrays it is given but never
        makes one, without numba's reference counting (``_nrt=False``), and inline it into
        its compiled callers (numba's own ``inline="always"``: ~20 % off the ``skelfix``
        kernel, whose helpers take twenty arguments each). Without ``_nrt=False`` every array
        passed to a helper costs an atomic increment and decrement per call: measured on the
        ``skelfix`` kernel, 40 % of its time."""
        flags: dict[str, Any] = {"_nrt": False, "inline": "always"}  # absent from the stubs
        return cast(F, numba.njit(cache=True, nogil=True, **flags)(fn))

    def jit_kernel(fn: F) -> F:
        """:func:`jit_noalloc` for a kernel that a frame loop calls with its arguments unpacked
        (``*rest``), which numba cannot inline."""
        no_nrt: dict[str, Any] = {"_nrt": False}  # numba's own flag, absent from its stubs
        return cast(F, numba.njit(cache=True, nogil=True, **no_nrt)(fn))

else:

    def jit(fn: F) -> F:
        """``SKELFIX_NO_JIT=1``: the kernel runs as written, interpreted."""
        return fn

    jit_noalloc = jit
    jit_kernel = jit


# Codes as plain module-level ints: compiled code reads them as constants.
P_NONE = int(Provenance.NONE)
P_TRACKED = int(Provenance.TRACKED)
P_UNTRACKED = int(Provenance.UNTRACKED)
P_FITTED = int(Provenance.FITTED)
P_ESTIMATED = int(Provenance.ESTIMATED)
P_PREDICTED = int(Provenance.PREDICTED)
P_SWAPPED = int(Provenance.SWAPPED)
S_INFERRED = int(State.INFERRED)
S_TRACKED = int(State.TRACKED)
