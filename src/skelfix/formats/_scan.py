"""One compiled pass over a text file of whitespace-separated numbers (the NTU reader's fast
path): every token's value, its integer value where it is one, and the token count of every
non-blank line.

Only the plain decimals skeleton files hold are taken (an optional sign, at most 15 significant
digits — 18 for integers such as 64-bit body ids —, an optional fraction and exponent, the
value's power of ten within ±22): each is then
an exactly representable integer divided or multiplied by an exactly representable power of
ten, which IEEE rounds correctly — the very float Python's ``float()`` gives. Anything else
(NaN, infinities, long mantissas, stray characters) makes the scan report failure, and the
careful reader takes over.
"""

from __future__ import annotations

import numpy as np

from ..model.jit import Arr, jit

__all__ = ["scan_numbers"]

_POW10 = np.array([10.0**k for k in range(23)])


@jit
def _scan(buf: Arr, pow10: Arr, values: Arr, ints: Arr, counts: Arr) -> tuple[int, int, bool]:
    """Fills ``values``/``ints`` per token and ``counts`` per non-blank line; returns
    (tokens, lines, ok).

    The position ``i`` is unsigned: compiled, a signed index is checked for a negative value
    (Python's ``a[-1]``) at every read of the buffer, which cost 30 % of the scan; each digit
    is read once and tested with one range check."""
    n, one = np.uint64(buf.shape[0]), np.uint64(1)
    i, n_tok, n_lines, on_line = np.uint64(0), 0, 0, 0
    while i < n:
        c = buf[i]
        if c == 10:  # \n ends a line
            if on_line > 0:
                counts[n_lines] = on_line
                n_lines += 1
                on_line = 0
            i += one
            continue
        if c == 32 or c == 9 or c == 13:
            i += one
            continue
        neg = False
        if c == 45 or c == 43:  # - +
            neg = c == 45
            i += one
        mant, digits, scale, seen, is_int = 0, 0, 0, False, True
        while i < n:
            d = int(buf[i]) - 48
            if d < 0 or d > 9:
                break
            if mant > 0 or d != 0:
                digits += 1
            mant = mant * 10 + d
            seen = True
            i += one
        if i < n and buf[i] == 46:  # .
            is_int = False
            i += one
            while i < n:
                d = int(buf[i]) - 48
                if d < 0 or d > 9:
                    break
                if mant > 0 or d != 0:
                    digits += 1
                mant = mant * 10 + d
                scale -= 1
                seen = True
                i += one
        if i < n and (buf[i] == 101 or buf[i] == 69):  # e E
            is_int = False
            i += one
            eneg = False
            if i < n and (buf[i] == 45 or buf[i] == 43):
                eneg = buf[i] == 45
                i += one
            e, e_seen = 0, False
            while i < n:
                d = int(buf[i]) - 48
                if d < 0 or d > 9:
                    break
                e = min(e * 10 + d, 10_000)
                e_seen = True
                i += one
            if not e_seen:
                return n_tok, n_lines, False
            scale += -e if eneg else e
        if not seen or digits > (18 if is_int else 15) or scale > 22 or scale < -22:
            return n_tok, n_lines, False
        if i < n and not (buf[i] == 32 or buf[i] == 9 or buf[i] == 13 or buf[i] == 10):
            return n_tok, n_lines, False
        v = float(mant)
        v = v * pow10[scale] if scale >= 0 else v / pow10[-scale]
        values[n_tok] = -v if neg else v
        ints[n_tok] = (-mant if neg else mant) if is_int else -(2**62)
        n_tok += 1
        on_line += 1
    if on_line > 0:
        counts[n_lines] = on_line
        n_lines += 1
    return n_tok, n_lines, True


#: the integer value of a token that is not an integer
NOT_INT = -(2**62)


def scan_numbers(text: str) -> tuple[Arr, Arr, Arr] | None:
    """``(values, ints, tokens per non-blank line)`` of ``text``, or ``None`` when it holds
    anything but plain decimals (or is not ASCII)."""
    try:
        raw = text.encode("ascii")
    except UnicodeEncodeError:
        return None
    buf = np.frombuffer(raw, dtype=np.uint8)
    cap = len(raw) // 2 + 1  # a token and its separator take two bytes at least
    values = np.empty(cap)
    ints = np.empty(cap, dtype=np.int64)
    counts = np.empty(cap + 1, dtype=np.int64)  # a non-blank line holds a token at least
    n_tok, n_lines, ok = _scan(buf, _POW10, values, ints, counts)
    if not ok:
        return None
    return values[:n_tok], ints[:n_tok], counts[:n_lines]
