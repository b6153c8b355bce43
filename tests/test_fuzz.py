"""Corrupted files of every format end in the documented error: FormatError (a SkelfixError),
shown by the CLI as exit code 2 and one line — never another exception, a traceback or a hang."""

from __future__ import annotations

import re
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skelfix
from skelfix.cli import main
from skelfix.errors import FormatError, SkelfixError, TruncatedFileError
from skelfix.synth.waving import waving

from .conftest import as_params, path_id, shared_files
from .samples import make_samples

FORMATS = [
    "skelfix-csv",
    "kinect-csv",
    "ntu",
    "bvh",
    "utkinect",
    "msr-action3d",
    "uiprmd-kinect",
    "uiprmd-vicon",
]
_fuzz = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
_NUMBER = re.compile(r"(?<![\w.])-?\d+\.\d+")


@pytest.fixture
def samples(tmp_path: Path) -> dict[str, Path]:
    return make_samples(tmp_path)


@contextmanager
def fresh(fmt: str) -> Iterator[Path]:
    """A new valid sample of ``fmt`` for one hypothesis example (examples must not share files)."""
    with tempfile.TemporaryDirectory() as d:
        yield make_samples(Path(d))[fmt]


def _read_ok_or_format_error(path: Path, fmt: str) -> skelfix.Recording | FormatError:
    try:
        return skelfix.read(path, fmt)
    except FormatError as e:
        error = e
    assert str(path.name) in str(error) or error.path, "the error must name the file"
    return error


@pytest.mark.parametrize("fmt", FORMATS)
def test_samples_are_valid(samples: dict[str, Path], fmt: str) -> None:
    rec = skelfix.read(samples[fmt])
    assert rec.meta["format"] == fmt
    assert rec.n_frames >= 1


@pytest.mark.parametrize("fmt", FORMATS)
def test_empty_file_is_a_format_error(samples: dict[str, Path], fmt: str) -> None:
    samples[fmt].write_text("")
    with pytest.raises(FormatError):
        skelfix.read(samples[fmt], fmt)


@pytest.mark.parametrize("fmt", FORMATS)
@_fuzz
@given(data=st.data())
def test_truncated_mid_line_is_reported_with_its_frame(fmt: str, data: st.DataObject) -> None:
    with fresh(fmt) as path:
        _truncate_and_check(path, fmt, data)


def _truncate_and_check(path: Path, fmt: str, data: st.DataObject) -> None:
    text = path.read_text()
    # Cut inside a line, leaving at least one field separator of that line behind the cut: a cut
    # inside the last number of a line leaves a valid, shorter number that no format can tell.
    cut_points = []
    for k in range(1, len(text) - 1):
        if text[k - 1] in "\n\r " or text[k] == "\n":
            continue
        rest = text[k:].split("\n", 1)[0]
        if any(sep in rest.rstrip(", \r") for sep in ", \t"):
            cut_points.append(k)
    cut = data.draw(st.sampled_from(cut_points))
    path.write_text(text[:cut])
    with pytest.raises(FormatError) as info:
        skelfix.read(path, fmt)
    err = info.value
    if isinstance(err, TruncatedFileError) and err.partial is not None:
        kept = skelfix.read(path, fmt, partial=True)
        assert kept.n_frames == err.partial.n_frames >= 1
        assert kept.meta["truncated_at_frame"] == err.frame


@pytest.mark.parametrize("fmt", FORMATS)
@_fuzz
@given(data=st.data())
def test_garbage_line_nan_and_dropped_fields(fmt: str, data: st.DataObject) -> None:
    with fresh(fmt) as path:
        _corrupt_and_check(path, fmt, data)


def _corrupt_and_check(path: Path, fmt: str, data: st.DataObject) -> None:
    lines = path.read_text().splitlines(keepends=True)
    how = data.draw(st.sampled_from(["garbage", "nan", "drop-field"]))
    k = data.draw(st.integers(0, len(lines) - 1))
    if how == "garbage":
        junk = data.draw(
            st.text(alphabet="abc xyz,;:{}#\t", min_size=1, max_size=30).filter(str.strip)
        )
        lines.insert(k, junk + "\n")
    else:
        candidates = [i for i, line in enumerate(lines) if _NUMBER.search(line)]
        k = data.draw(st.sampled_from(candidates))
        numbers = list(_NUMBER.finditer(lines[k]))
        m = data.draw(st.sampled_from(numbers))
        repl = data.draw(st.sampled_from(["nan", "inf", "-inf"])) if how == "nan" else ""
        line = lines[k]
        if how == "drop-field":  # remove the number and one separator
            end = m.end() + 1 if m.end() < len(line) and line[m.end()] in ", " else m.end()
            lines[k] = line[: m.start()] + line[end:]
        else:
            lines[k] = line[: m.start()] + repl + line[m.end() :]
    path.write_text("".join(lines))
    result = _read_ok_or_format_error(path, fmt)
    if how == "nan":
        assert isinstance(result, FormatError), "a NaN/inf in the file must be refused"
    if how == "garbage" and fmt not in ("skelfix-csv",):
        assert isinstance(result, FormatError)


@pytest.mark.parametrize("fmt", ["ntu", "kinect-csv", "utkinect", "uiprmd-kinect"])
def test_wrong_joint_count_is_named(samples: dict[str, Path], fmt: str) -> None:
    path = samples[fmt]
    text = path.read_text()
    if fmt == "ntu":
        lines = text.splitlines()
        lines[3] = "24"
        text = "\n".join(lines) + "\n"
        expect = "joint count"
    else:
        sep = " " if fmt == "utkinect" else ","
        lines = text.splitlines()
        lines[1] = sep.join(lines[1].rstrip(",").split(sep)[:-3]) + sep
        text = "\n".join(lines) + "\n"
        expect = "wrong number|fields"
    path.write_text(text)
    with pytest.raises(FormatError, match=expect) as info:
        skelfix.read(path, fmt)
    assert info.value.line is not None


@pytest.mark.parametrize(
    "path",
    as_params([p for p in shared_files() if p.suffix in (".csv", ".skeleton", ".bvh")][:6]),
    ids=path_id,
)
def test_real_files_cut_in_half_fail_cleanly_in_the_cli(
    tmp_path: Path, path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = path.read_bytes()
    cut = tmp_path / path.name
    cut.write_bytes(data[: len(data) // 2])
    assert main(["info", str(cut)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("skelfix: error: ")
    assert "frame" in err
    assert main(["info", str(cut), "--partial"]) == 0


def _take(folder: Path) -> Path:
    p = folder / "take.csv"
    skelfix.write(waving(seconds=1.0, seed=1), p)
    return p


def test_cli_reports_missing_and_binary_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["info", str(tmp_path / "nope.skeleton")]) == 2
    assert (
        capsys.readouterr().err
        == f"skelfix: error: {tmp_path / 'nope.skeleton'}: no such file or directory\n"
    )
    assert main(["info", str(tmp_path)]) == 2  # the system's errors in words, not [Errno 21]
    assert capsys.readouterr().err == f"skelfix: error: {tmp_path}: is a directory\n"
    assert main(["convert", str(_take(tmp_path)), "/proc/x.csv"]) == 2  # not the temporary file
    assert capsys.readouterr().err.startswith("skelfix: error: /proc/x.csv: cannot write here")
    blob = tmp_path / "x.csv"
    blob.write_bytes(bytes(range(256)) * 4)
    assert main(["info", str(blob)]) == 2
    assert "binary" in capsys.readouterr().err


@_fuzz
@given(blob=st.binary(min_size=0, max_size=400))
def test_random_bytes_never_escape_as_another_exception(blob: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        for name in ("r.csv", "r.skeleton", "r.bvh", "r.txt"):
            p = Path(d) / name
            p.write_bytes(blob)
            message = "read"
            try:
                skelfix.read(p)
            except SkelfixError as e:
                message = str(e)
            assert message
