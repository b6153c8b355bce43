"""Helpers shared by the text readers: decoding, number parsing with precise errors."""

from __future__ import annotations

import gzip
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import orjson

from ..errors import FormatError

if TYPE_CHECKING:
    from ..model.recording import Recording
    from ..model.skeleton import Topology

__all__ = [
    "cut_short",
    "decode",
    "fmt_float",
    "fmt_floats",
    "fmt_points",
    "parse_float",
    "parse_floats",
    "parse_int",
    "read_text",
    "recording_meta",
    "require_topology",
]


#: a gzip file is read whole into memory; more than this (bytes) is refused (a zip bomb)
MAX_GUNZIPPED = 1 << 30


def read_text(path: Path) -> str:
    """The file's text, gunzipped when it is gzip (``.gz``); ``FormatError`` when it is not
    text (binary, bad UTF-8) or unzips to more than :data:`MAX_GUNZIPPED` bytes."""
    data = path.read_bytes()
    if data[:2] == b"\x1f\x8b":
        try:
            with gzip.GzipFile(fileobj=io.BytesIO(data)) as gz:
                data = gz.read(MAX_GUNZIPPED + 1)
        except (OSError, EOFError) as e:
            raise FormatError(f"a broken gzip file ({e})", path=str(path)) from None
        if len(data) > MAX_GUNZIPPED:
            raise FormatError(f"unzips to more than {MAX_GUNZIPPED >> 20} MiB", path=str(path))
    return decode(data, str(path))


def suffix(path: Path) -> str:
    """The extension that names the format: ``.txt`` for ``take.txt.gz``."""
    p = path.with_suffix("") if path.suffix.lower() == ".gz" else path
    return p.suffix.lower()


def decode(data: bytes, where: str) -> str:
    if b"\x00" in data[:65536]:
        raise FormatError("binary data where text was expected", path=where)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise FormatError(f"not UTF-8 text (byte {e.start})", path=where) from None


def parse_float(token: str, *, path: str, line: int, what: str, finite: bool = True) -> float:
    """A float from one token; ``FormatError`` naming ``what`` when it is not a finite number."""
    try:
        value = float(token)
    except ValueError:
        raise FormatError(
            f"{what} is not a number", path=path, line=line, expected="a number", found=token
        ) from None
    if finite and not math.isfinite(value):
        raise FormatError(
            f"{what} is not finite", path=path, line=line, expected="a finite number", found=token
        )
    return value


def parse_int(token: str, *, path: str, line: int, what: str) -> int:
    try:
        return int(token)
    except ValueError:
        raise FormatError(
            f"{what} is not an integer", path=path, line=line, expected="an integer", found=token
        ) from None


def fmt_float(value: float) -> str:
    """Shortest text that reads back to exactly the same float (orjson's; ``repr`` for ±inf,
    which orjson writes as null); NaN as empty."""
    v = float(value)
    if math.isfinite(v):
        return orjson.dumps(v).decode()
    return "" if math.isnan(v) else repr(v)


def fmt_floats(values: npt.ArrayLike) -> list[str]:
    """:func:`fmt_float` of every value (flattened), in one pass: orjson's shortest round-trip
    text (Ryu; ``1e-7`` where ``repr`` says ``1e-07``), 15-20 times faster than ``repr`` per
    value, which made writing a CSV ten times slower than cleaning it."""
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    if flat.size == 0:
        return []
    tokens = orjson.dumps(flat.tolist())[1:-1].decode().split(",")
    odd = ~np.isfinite(flat)  # orjson writes NaN and ±inf as null
    for i in np.flatnonzero(odd).tolist():
        tokens[i] = fmt_float(flat[i])
    return tokens


def fmt_points(points: npt.ArrayLike) -> list[str]:
    """``x,y,z`` of every point ``(N, 3)``, each coordinate as :func:`fmt_floats` writes it
    (one orjson call on the array: its nested lists are already the rows' text)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        return []
    if np.isinf(pts).any():  # orjson would write null: the per-value path says inf
        flat = fmt_floats(pts)
        return [",".join(flat[k : k + 3]) for k in range(0, len(flat), 3)]
    raw = orjson.dumps(np.ascontiguousarray(pts), option=orjson.OPT_SERIALIZE_NUMPY)
    text = raw[2:-2].replace(b"null", b"").decode()
    return text.split("],[")


def parse_floats(
    tokens: list[str], *, path: str, line: int, what: str, finite: bool = True
) -> list[float]:
    """Floats from tokens; the error names the 1-based field within ``what``."""
    out: list[float] = []
    for k, tok in enumerate(tokens):
        out.append(
            parse_float(tok, path=path, line=line, what=f"{what} field {k + 1}", finite=finite)
        )
    return out


def recording_meta(
    fmt: str, source: str, frame: str, rate_hz: float | None, has_states: bool, **extra: Any
) -> dict[str, Any]:
    """The ``Recording.meta`` every reader fills in (keys documented on :class:`Recording`)."""
    meta: dict[str, Any] = {
        "format": fmt,
        "source": source,
        "frame": frame,
        "units": "m",
        "has_states": has_states,
    }
    if rate_hz is not None:
        meta["frame_rate_hz"] = rate_hz
    meta.update(extra)
    return meta


def require_topology(rec: Recording, topology: Topology, what: str) -> None:
    """``FormatError`` unless a writer's recording has the topology its format holds."""
    if rec.topology is not topology:
        raise FormatError(
            f"{what} holds {topology.name} joints only",
            expected=f"topology {topology.name}",
            found=rec.topology.name,
        )


def cut_short(text: str, line_no: int, n_lines: int, found: int, expected: int) -> bool:
    """Whether a short line is where the file was cut: the last line, no newline after it."""
    return line_no == n_lines and found < expected and not text.endswith(("\n", "\r"))
