"""How much memory a reader may take for a file, checked before it allocates.

A recording holds every body over every frame of the take (dense arrays), so a file that names
many bodies, or many joints, and then many frames without them asks for far more memory than it
holds data: 64 NTU ids and then 100,000 empty frames would be 4 GB for 363 kB. Each reader works
out what its arrays will take from the counts it has read and calls :func:`check_arrays` before
it allocates them. A real take holds a few times its arrays' size at most (a Kinect CSV row is
about 60 bytes for the 25 its joint takes); a long recording whose ids change as people come and
go can reach some tens of times. So the allowance is :data:`PER_FILE_BYTE` times the file's size,
and never less than :data:`FLOOR_BYTES`.
"""

from __future__ import annotations

from ..errors import FormatError

__all__ = ["FLOOR_BYTES", "PER_FILE_BYTE", "allowance", "check_arrays"]

#: bytes of arrays a reader may hold per byte of the file it reads
PER_FILE_BYTE = 100
#: a reader may always hold this much (bytes), however small the file
FLOOR_BYTES = 1 << 30


def allowance(file_bytes: int) -> int:
    """Bytes of arrays a reader may hold for a file of ``file_bytes``."""
    return max(FLOOR_BYTES, PER_FILE_BYTE * max(file_bytes, 0))


def _size(n: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} bytes"


def check_arrays(need: int, file_bytes: int, what: str, where: str) -> None:
    """``FormatError`` when arrays of ``need`` bytes exceed the file's :func:`allowance`.

    ``what`` says what the file asks for ("64 bodies over 100,000 frames"), for the message.
    """
    allowed = allowance(file_bytes)
    if need > allowed:
        raise FormatError(
            f"{what} would take {_size(need)} of memory for {_size(file_bytes)} of file",
            path=where,
            expected=f"at most {_size(allowed)} ({PER_FILE_BYTE} times the file, "
            f"{_size(FLOOR_BYTES)} at least)",
        )
