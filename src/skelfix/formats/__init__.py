"""Readers and writers of skeleton recordings, one module per format.

:func:`read` picks a reader from the file's extension and, where an extension is shared
(``.csv``, ``.txt``), from its content; :func:`write` picks a writer from the extension, with
``.csv`` meaning the project's CSV unless ``fmt`` says otherwise. Both raise
:class:`~skelfix.errors.SkelfixError` subclasses with the file and place named.

==================  ============  ====  =====  ============================================
name                extensions    read  write  what
==================  ============  ====  =====  ============================================
``skelfix-csv``     .csv          yes   yes    the project's tidy CSV (:mod:`.table`)
``kinect-csv``      .csv          yes   yes    Microsoft KinectReader Kinect v2 CSV
``ntu``             .skeleton     yes   yes    NTU RGB+D skeleton text
``bvh``             .bvh          yes   yes    Biovision hierarchy (mocap; writes Kinect v2)
``utkinect``        .txt          yes   no     UTKinect-Action3D joints (Kinect v1)
``utkinect-labels`` .txt          yes   no     UTKinect ``actionLabel.txt`` (no skeletons)
``msr-action3d``    .txt          yes   no     MSR Action3D real-world skeletons (Kinect v1)
``uiprmd-kinect``   .txt          yes   no     UI-PRMD Kinect positions + angles pair
``uiprmd-vicon``    .txt          yes   no     UI-PRMD Vicon marker positions + angles pair
``npz``             .npz          yes   yes    NumPy arrays of the whole recording (:mod:`.npz`)
==================  ============  ====  =====  ============================================
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TextIO

from ..errors import FormatError, RecordingError, TruncatedFileError, UnknownFormatError
from ..model.recording import Recording
from ..model.skeleton import KINECT_V2, TOPOLOGIES, Topology
from ._text import read_text, suffix
from .bvh import read_bvh
from .bvh_write import bvh_frames, write_bvh
from .kinect_csv import read_kinect_csv, write_kinect_csv
from .kinect_v1 import read_msr_action3d, read_utkinect
from .npz import read_npz, write_npz
from .ntu import read_ntu, write_ntu
from .table import HEADER, read_table, write_table
from .uiprmd import read_uiprmd_kinect, read_uiprmd_vicon

__all__ = [
    "FORMATS",
    "Format",
    "ReadOptions",
    "atomic_output",
    "detect_format",
    "for_output",
    "frames_written",
    "read",
    "write",
    "write_atomically",
    "writer_for",
]  # fmt: skip

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReadOptions:
    """Reader settings: ``bvh_unit_m`` metres per BVH unit (None: CMU), CSV ``topology``."""

    bvh_unit_m: float | None = None
    topology: Topology | None = None


Reader = Callable[[Path, str, ReadOptions], Recording]
Writer = Callable[[Recording, TextIO], None]
BytesReader = Callable[[Path], Recording]
BytesWriter = Callable[[Recording, IO[bytes]], None]


@dataclass(frozen=True)
class Format:
    name: str
    extensions: tuple[str, ...]
    description: str
    reader: Reader | None = None
    writer: Writer | None = None
    #: a binary format's reader and writer (of bytes, not text; ``reader``/``writer`` None)
    bytes_reader: BytesReader | None = None
    bytes_writer: BytesWriter | None = None

    @property
    def readable(self) -> bool:
        return self.reader is not None or self.bytes_reader is not None

    @property
    def writable(self) -> bool:
        return self.writer is not None or self.bytes_writer is not None


FORMATS: dict[str, Format] = {
    f.name: f
    for f in (
        Format(
            "skelfix-csv",
            (".csv",),
            "skelfix tidy CSV",
            lambda p, t, o: read_table(p, t, o.topology),
            write_table,
        ),
        Format(
            "kinect-csv",
            (".csv",),
            "Microsoft Kinect v2 CSV (KinectReader)",
            lambda p, t, o: read_kinect_csv(p, t),
            write_kinect_csv,
        ),
        Format(
            "ntu", (".skeleton",), "NTU RGB+D .skeleton", lambda p, t, o: read_ntu(p, t), write_ntu
        ),
        Format(
            "bvh",
            (".bvh",),
            "Biovision hierarchy",
            lambda p, t, o: read_bvh(p, t, o.bvh_unit_m),
            write_bvh,
        ),
        Format(
            "utkinect", (".txt",), "UTKinect-Action3D joints", lambda p, t, o: read_utkinect(p, t)
        ),
        Format("utkinect-labels", (".txt",), "UTKinect action labels (no skeletons)"),
        Format(
            "msr-action3d",
            (".txt",),
            "MSR Action3D skeletons",
            lambda p, t, o: read_msr_action3d(p, t),
        ),
        Format(
            "uiprmd-kinect",
            (".txt",),
            "UI-PRMD Kinect positions/angles pair",
            lambda p, t, o: read_uiprmd_kinect(p, t),
        ),
        Format(
            "uiprmd-vicon",
            (".txt",),
            "UI-PRMD Vicon positions/angles pair",
            lambda p, t, o: read_uiprmd_vicon(p, t),
        ),
        Format(
            "npz", (".npz",), "NumPy arrays (.npz)", bytes_reader=read_npz, bytes_writer=write_npz
        ),
    )
}


def _first_line(text: str) -> str:
    for line in text.splitlines():
        if line.strip():
            return line.strip()
    return ""


def _sniff(text: str) -> str | None:
    """The format a file's content looks like, from its first non-blank line."""
    first = _first_line(text)
    if not first:
        return None
    if first.split(",")[:2] == list(HEADER[:2]):
        return "skelfix-csv"
    if first.split()[0] == "HIERARCHY":
        return "bvh"
    if "," in first:
        fields = first.rstrip(",").split(",")
        if len(fields) == 101:
            return "kinect-csv"
        if len(fields) == 66:
            return "uiprmd-kinect"
        if len(fields) == 117:
            return "uiprmd-vicon"
        return None
    words = first.split()
    if len(words) == 61:
        return "utkinect"
    if len(words) == 4:
        return "msr-action3d"
    if len(words) == 1 and first.startswith("s") and "_e" in first:
        return "utkinect-labels"
    if len(words) == 1 and first.isdigit():
        return "ntu"
    return None


def _by_extension(path: Path) -> list[str]:
    """The formats whose extensions include ``path``'s."""
    ext = suffix(path)
    return [f.name for f in FORMATS.values() if ext in f.extensions]


def detect_format(path: Path, text: str) -> str:
    """Format name for a file: by unique extension, else by content; raises when unknown."""
    by_ext = _by_extension(path)
    if len(by_ext) == 1:
        return by_ext[0]
    sniffed = _sniff(text)
    if sniffed is not None and (not by_ext or sniffed in by_ext):
        return sniffed
    if not text.strip():
        raise FormatError("empty file", path=str(path), expected="a skeleton recording")
    known = ", ".join(sorted(FORMATS))
    raise UnknownFormatError(
        f"{path}: cannot tell the format from the name or the content; name it, one of {known}",
        parameter="fmt",
    )


def read(
    path: str | os.PathLike[str],
    fmt: str | None = None,
    *,
    partial: bool = False,
    options: ReadOptions | None = None,
) -> Recording:
    """Read a recording.

    Args:
        path: the file.
        fmt: a name from :data:`FORMATS`; detected when ``None``.
        partial: when the file is truncated, return the frames read before the break (with
            ``meta["truncated_at_frame"]``) instead of raising :class:`TruncatedFileError`.
        options: reader settings.
    """
    p = Path(path)
    by_ext = _by_extension(p)
    named = fmt or (by_ext[0] if len(by_ext) == 1 else None)  # known before reading, or not
    binary = FORMATS.get(named or "")
    if binary is not None and binary.bytes_reader is not None:
        return binary.bytes_reader(p)
    text = read_text(p)
    name = named or detect_format(p, text)
    spec = FORMATS.get(name)
    if spec is None:
        raise UnknownFormatError(f"unknown format {name!r}; known: {', '.join(sorted(FORMATS))}")
    if spec.reader is None:
        raise UnknownFormatError(f"{p}: {spec.description}: holds no skeletons to read")
    try:
        return spec.reader(p, text, options or ReadOptions())
    except TruncatedFileError as e:
        if not partial or e.partial is None:
            raise
        log.warning("%s; keeping the %d complete frames read before it", e, e.partial.n_frames)
        e.partial.meta["truncated_at_frame"] = e.frame
        return e.partial


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def writer_for(path: str | os.PathLike[str], fmt: str | None = None) -> Format:
    """The writer of ``fmt``, or of ``path``'s extension; ``UnknownFormatError`` when none is
    (checked before work whose result would have nowhere to go)."""
    return _writer_for(Path(path), fmt)


def _writer_for(path: Path, fmt: str | None) -> Format:
    if fmt is None:
        ext = path.suffix.lower()
        cands = [f for f in FORMATS.values() if ext in f.extensions and f.writable]
        if not cands:
            raise UnknownFormatError(f"{path}: no writer for extension {ext!r}")
        return cands[0]  # .csv -> skelfix-csv (listed first)
    spec = FORMATS.get(fmt)
    if spec is None or not spec.writable:
        writable = ", ".join(n for n, f in FORMATS.items() if f.writable)
        raise UnknownFormatError(f"no writer named {fmt!r}; writers: {writable}")
    return spec


def write(rec: Recording, path: str | os.PathLike[str], fmt: str | None = None) -> str:
    """Write a recording atomically (a temporary file renamed into place). Returns the format."""
    p = Path(path)
    spec = _writer_for(p, fmt)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise FileNotFoundError(f"cannot write {p}: no such folder {folder}")
    data: bytes
    if spec.bytes_writer is not None:
        raw = io.BytesIO()
        spec.bytes_writer(rec, raw)
        data = raw.getvalue()
    else:
        assert spec.writer is not None
        buf = io.StringIO()
        spec.writer(rec, buf)
        data = buf.getvalue().encode("utf-8")
    write_atomically(p, data)
    return spec.name


def frames_written(rec: Recording, fmt: str) -> int:
    """The frames a file of ``fmt`` holds for ``rec``: a BVH its one body's, from its first
    frame to its last on a uniform grid; every other format every frame."""
    return bvh_frames(rec) if fmt == "bvh" else rec.n_frames


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str]) -> Iterator[IO[bytes]]:
    """A binary file to write ``path`` through: a temporary file beside it, renamed into place
    when the block ends, removed if it raises, so an interrupted write leaves the old file
    whole, or none (every file skelfix writes)."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{p.name}.", suffix=".tmp")
    except OSError as e:  # said of the file asked for, not of the temporary one
        raise OSError(e.errno, f"cannot write here: {e.strerror}", str(p)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
        # mkstemp makes the file private (0600); a recording is an ordinary file: 0666 & ~umask.
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_atomically(path: str | os.PathLike[str], data: bytes) -> None:
    """``data`` to ``path`` through :func:`atomic_output`."""
    with atomic_output(path) as fh:
        fh.write(data)


def for_output(rec: Recording, output: str, to: str | None, body: str | None,
                kinect_v2: bool) -> tuple[Recording, str]:  # fmt: skip
    """The recording as the output format can hold it, and a note of what was done: one body
    (chosen with ``--body``) for single-body formats, Kinect v2 joints where the format needs
    them or where the skelfix CSV could not name the skeleton when read back."""
    if body is not None:
        b = rec.body(body)
        rec = Recording(times=rec.times, topology=rec.topology, bodies=[b], meta=rec.meta)
    suffix = Path(output).suffix.lower()
    fmt = to or next((n for n, f in FORMATS.items() if suffix in f.extensions and f.writable), "")
    if fmt in ("bvh", "kinect-csv") and len(rec.bodies) > 1:
        ids = ", ".join(b.id for b in rec.bodies)
        raise RecordingError(f"{fmt} holds one body and {Path(output).name} would lose "
                             f"{len(rec.bodies) - 1}: choose one (ids: {ids})",
                             parameter="body")  # fmt: skip
    note = ""
    unknown = rec.topology.name not in TOPOLOGIES
    if rec.topology is not KINECT_V2 and (
        kinect_v2 or fmt in ("kinect-csv", "ntu", "bvh") or (fmt == "skelfix-csv" and unknown)
    ):
        from ..model.mapping import to_kinect_v2

        rec = to_kinect_v2(rec)
        note = ", mapped onto Kinect v2 joints"
    return rec, note
