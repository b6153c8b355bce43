"""The attacker's fuzz, in CI's time: every format's file mutated where it counts (numbers made
huge or negative, lines repeated thousands of times, cut, bytes flipped) and read in a forked
child under an address-space limit, so that a crash (a signal such as the SIGILL a 7 GB npz
gave), a MemoryError or any exception but the documented SkelfixError is seen for what it is.

One parent imports skelfix and compiles the readers once; each case is a fork of it (a fork
server), so hundreds of cases take seconds."""

from __future__ import annotations

import io
import os
import random
import re
import resource
import signal
import traceback
import zipfile
from pathlib import Path

import numpy as np
import pytest

import skelfix
from skelfix.errors import SkelfixError
from skelfix.synth.waving import waving

from .samples import make_samples

_INT = re.compile(rb"(?<![\w.-])\d+(?![\w.])")
_OK, _REFUSED, _MEMORY, _OTHER = 0, 1, 3, 4
#: address space a child may take beyond the parent's own (the readers' allowance is 1 GiB)
_HEADROOM = 3 << 30


def _vm_size() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmSize in /proc/self/status")


def _read_in_child(path: Path, report: Path, limit: int) -> int:
    """Exit code of a fork that reads ``path`` (see the codes above); what went wrong in
    ``report``."""
    pid = os.fork()
    if pid == 0:  # the child: never returns
        code = _OTHER
        try:
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
            signal.alarm(60)
            skelfix.read(path)
            code = _OK
        except SkelfixError:
            code = _REFUSED
        except MemoryError:
            code = _MEMORY
        except BaseException:
            report.write_text(traceback.format_exc())
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        return -os.WTERMSIG(status)
    return os.WEXITSTATUS(status)


def _mutants(data: bytes, rng: random.Random, n: int) -> list[bytes]:
    """``n`` hostile variants of a text file's bytes."""
    lines = data.splitlines(keepends=True)
    ints = list(_INT.finditer(data))
    out = []
    for _ in range(n):
        kind = rng.randrange(5)
        if kind == 0 and ints:  # a count or index made huge, negative or zero
            m = rng.choice(ints)
            new = rng.choice([b"0", b"-1", b"-100000000000000000000", b"99999999", b"10" * 30,
                              str(rng.randrange(2, 10**6)).encode()])  # fmt: skip
            out.append(data[: m.start()] + new + data[m.end() :])
        elif kind == 1 and lines:  # a line repeated thousands of times
            k = rng.randrange(len(lines))
            out.append(b"".join(lines[:k] + [lines[k]] * rng.choice([2, 1000, 30000]) + lines[k:]))
        elif kind == 2:  # cut anywhere
            out.append(data[: rng.randrange(len(data) + 1)])
        elif kind == 3:  # bytes flipped
            b = bytearray(data)
            for _ in range(rng.randrange(1, 8)):
                b[rng.randrange(len(b))] = rng.randrange(256)
            out.append(bytes(b))
        else:  # a line dropped
            k = rng.randrange(max(len(lines), 1))
            out.append(b"".join(lines[:k] + lines[k + 1 :]))
    return out


def _npz_mutants(data: bytes, rng: random.Random, n: int) -> list[bytes]:
    """Archives whose arrays were replaced by others of hostile shape, kind or size."""
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        arrays = {i.filename: zf.read(i) for i in zf.infolist()}
    hostile = [np.zeros((1, 3)), np.zeros(0), np.array(["x"] * 3), np.full(4, np.inf),
               np.zeros((2, 10**6), np.int8), np.array(7), np.zeros((0, 0, 25, 3))]  # fmt: skip
    out = []
    for _ in range(n):
        name = rng.choice(sorted(arrays))
        buf = io.BytesIO()
        np.lib.format.write_array(buf, rng.choice(hostile))  # type: ignore[no-untyped-call]
        members = dict(arrays, **{name: buf.getvalue()})
        if rng.random() < 0.3:
            del members[rng.choice(sorted(members))]
        blob = io.BytesIO()
        method = rng.choice([zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
        with zipfile.ZipFile(blob, "w", method) as zf:
            for k, v in members.items():
                zf.writestr(k, v)
        raw = bytearray(blob.getvalue())
        if rng.random() < 0.2:  # and sometimes a byte of the zip itself flipped
            raw[rng.randrange(len(raw))] = rng.randrange(256)
        out.append(bytes(raw))
    return out


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the fork server needs os.fork")
def test_mutated_files_of_every_format_end_in_skelfix_errors(tmp_path: Path) -> None:
    (tmp_path / "samples").mkdir()
    samples = make_samples(tmp_path / "samples")
    skelfix.write(waving(seconds=1.0, seed=3), tmp_path / "samples" / "sample.npz")
    rng = random.Random(20261225)
    for path in samples.values():  # compile every reader in the parent, once
        skelfix.read(path)
    limit = _vm_size() + _HEADROOM
    cases = tmp_path / "cases"
    cases.mkdir()
    report = tmp_path / "report.txt"
    bad: list[str] = []
    counts = {_OK: 0, _REFUSED: 0}
    sources = [*samples.values(), tmp_path / "samples" / "sample.npz"]
    for src in sources:
        data = src.read_bytes()
        mutate = _npz_mutants if src.suffix == ".npz" else _mutants
        for k, blob in enumerate(mutate(data, rng, 40)):
            # UI-PRMD files are found by their folder: the mutant keeps its name and folder.
            target = src if src.parent.name in ("kinect", "vicon") else cases / f"{k}{src.name}"
            original = src.read_bytes() if target == src else None
            target.write_bytes(blob)
            code = _read_in_child(target, report, limit)
            if original is not None:
                target.write_bytes(original)
            if code in counts:
                counts[code] += 1
                continue
            what = {_MEMORY: "MemoryError", _OTHER: report.read_text()[-600:]}.get(code)
            bad.append(f"{src.name} mutant {k}: {what or f'killed by signal {-code}'}")
    assert not bad, f"{len(bad)} cases:\n" + "\n".join(bad[:5])
    # The mutations reach the readers: some files still read, many are refused.
    assert counts[_OK] > 20, counts
    assert counts[_REFUSED] > 100, counts
