"""Cleaning whole datasets: one per-file function mapped over files, in this process, in local
worker processes (``jobs``), or on a Dask cluster (``dask``: a ``distributed`` scheduler's
address), so that the same command scales from a laptop to a cluster.

- **Plan** (:func:`plan`): the inputs are a folder (every file under it a reader knows, by
  extension) or a glob; each output keeps the input's path below the folder (below the glob's
  fixed part), with the output format's extension.
- **Resumable**: ``OUTDIR/.skelfix-clean.jsonl`` records, per output, the input's size and
  modification time and the settings (one line appended per finished file); a file already
  done with the same input and settings is skipped. Each output is written atomically
  (:func:`skelfix.write`), and its line after it, so an interrupted run loses at most the
  files in flight and those of the last second.
- **One bad file never stops the run**: its one-line reason is kept (:class:`FileResult`) and
  the summary lists it.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError, MissingExtraError, SkelfixError
from ..formats import FORMATS, ReadOptions, for_output, read, write
from ..formats.body import read_body
from ..model.recording import Recording
from ..model.skeleton import topology_by_name
from ..pipeline import clean, clean_many
from .account import account

__all__ = [
    "CHUNK",
    "MANIFEST",
    "CleanTask",
    "FileResult",
    "clean_file",
    "clean_files",
    "plan",
    "run_tasks",
    "summary",
]

#: the record of finished files in the output folder
MANIFEST = ".skelfix-clean.jsonl"
#: files cleaned together in one batch (one task for a worker)
CHUNK = 16
#: extensions that hold skeletons (a folder's other files are not inputs)
_EXTENSIONS = {e for f in FORMATS.values() if f.readable for e in f.extensions} | {
    e + ".gz" for f in FORMATS.values() if f.reader is not None for e in f.extensions
}


@dataclass(frozen=True)
class CleanTask:
    """One file to clean (paths as strings: tasks travel to worker processes)."""

    src: str
    dst: str
    method: str
    rate: float | None = None
    drop_after_s: float = 1.0
    to: str | None = None
    #: the reader (None: detected), keep a truncated file's frames, the reader's options
    fmt: str | None = None
    partial: bool = False
    bvh_unit_m: float | None = None
    topology: str | None = None
    #: a known person's body file (``--body``): the takes' bodies that are them start from it
    body: str | None = None

    def key(self) -> dict[str, Any]:
        """What decides whether an earlier output is still good."""
        st = os.stat(self.src)
        key = {"src": self.src, "size": st.st_size, "mtime_ns": st.st_mtime_ns,
               "method": self.method, "rate": self.rate, "drop_after_s": self.drop_after_s,
               "to": self.to, "fmt": self.fmt, "partial": self.partial,
               "bvh_unit_m": self.bvh_unit_m, "topology": self.topology}  # fmt: skip
        if self.body is not None:  # its lengths, not its name, decide the output
            key["body"] = hashlib.sha256(Path(self.body).read_bytes()).hexdigest()
        return key

    def options(self) -> ReadOptions:
        topo = topology_by_name(self.topology) if self.topology else None
        return ReadOptions(bvh_unit_m=self.bvh_unit_m, topology=topo)


@dataclass
class FileResult:
    src: str
    dst: str
    frames: int = 0
    body_frames: int = 0
    seconds: float = 0.0
    skipped: bool = False
    error: str | None = None
    #: what cleaning repaired (:func:`skelfix.dataset.account.account`)
    repairs: dict[str, Any] | None = None


_FILE_ERRORS = (SkelfixError, ValueError, OSError, UnicodeDecodeError)


def _reason(e: Exception) -> str:
    return f"{type(e).__name__}: {e}".splitlines()[0][:300]


def clean_file(task: CleanTask) -> FileResult:
    """Read, clean and write one file; never raises for a bad file (the reason is returned)."""
    return clean_files([task])[0]


def clean_files(tasks: Sequence[CleanTask]) -> list[FileResult]:
    """Several files in one go: read each, clean those of one topology and settings together
    (every body of every file in one batch: one compiled call per frame for all of them),
    write each; a bad file gets its reason and the others go on."""
    t0 = time.perf_counter()
    results = [FileResult(t.src, t.dst) for t in tasks]
    groups: dict[tuple[Any, ...], list[tuple[int, Recording]]] = {}
    for k, task in enumerate(tasks):
        try:
            rec = read(task.src, task.fmt, partial=task.partial, options=task.options())
        except _FILE_ERRORS as e:
            results[k].error = _reason(e)
            continue
        key = (rec.topology.name, task.method, task.rate, task.drop_after_s, task.body)
        groups.setdefault(key, []).append((k, rec))
    for (_, method, rate, drop_after_s, body_file), members in groups.items():
        try:
            body = read_body(body_file) if body_file else None
            outs = clean_many([r for _, r in members], method, rate_hz=rate,
                              drop_after_s=drop_after_s, body=body)  # fmt: skip
        except _FILE_ERRORS:  # one of them cannot be cleaned: each alone, to say which
            outs = []
            for _, r in members:
                try:
                    body = read_body(body_file) if body_file else None
                    outs.append(clean(r, method, rate=rate, drop_after_s=drop_after_s,
                                      body=body))  # fmt: skip
                except _FILE_ERRORS as e:
                    outs.append(e)  # type: ignore[arg-type]
        for (k, rec), out in zip(members, outs, strict=True):
            task, res = tasks[k], results[k]
            if isinstance(out, Exception):
                res.error = _reason(out)
                continue
            try:
                fitted, _ = for_output(out, task.dst, task.to, None, False)
                Path(task.dst).parent.mkdir(parents=True, exist_ok=True)
                write(fitted, task.dst, task.to)
            except _FILE_ERRORS as e:
                res.error = _reason(e)
                continue
            res.frames = rec.n_frames
            res.body_frames = int(sum(int(b.present.sum()) for b in rec.bodies))
            res.repairs = account(rec, out)
    per_file = (time.perf_counter() - t0) / max(len(tasks), 1)
    for res in results:
        res.seconds = per_file
    return results


def _is_glob(text: str) -> bool:
    return any(c in text for c in "*?[")


def plan(
    source: str,
    outdir: Path,
    method: str,
    *,
    rate: float | None = None,
    drop_after_s: float = 1.0,
    to: str | None = None,
    options: ReadOptions | None = None,
    fmt: str | None = None,
    partial: bool = False,
    body: str | None = None,
) -> list[CleanTask]:
    """The tasks for a folder or a glob of recordings (sorted; outputs mirror the inputs), every
    path absolute (workers elsewhere, a Dask cluster's, have other working folders), checked
    by :func:`check_outputs` before any is run."""
    if _is_glob(source):
        root = Path(source.split("*")[0].split("?")[0].split("[")[0])
        root = root if root.is_dir() else root.parent
        files = sorted(Path(p) for p in glob.glob(source, recursive=True) if Path(p).is_file())
    else:
        root = Path(source)
        if not root.is_dir():
            raise ConfigError(f"no such folder: {source}")
        files = sorted(p for p in root.rglob("*") if p.is_file() and _readable(p))
    if not files:
        raise ConfigError(f"no recordings in {source}")
    ext = FORMATS[to].extensions[0] if to else ".csv"
    opts = options or ReadOptions()
    topo = opts.topology.name if opts.topology is not None else None
    known = str(Path(body).resolve()) if body is not None else None
    root, out_root = root.resolve(), outdir.resolve()
    if out_root == root or out_root.is_relative_to(root):
        raise ConfigError(f"the output folder {outdir} is inside the input {source}: the cleaned "
                          "files would be read as recordings next time; choose a folder outside "
                          "it", parameter="output")  # fmt: skip
    tasks = []
    for f in files:
        f = f.resolve()
        rel = f.relative_to(root) if f.is_relative_to(root) else Path(f.name)
        name = rel.name[: -len(".gz")] if rel.name.endswith(".gz") else rel.name
        dst = out_root / rel.parent / (Path(name).stem + ext)
        tasks.append(CleanTask(str(f), str(dst), method, rate, drop_after_s, to, fmt, partial,
                               opts.bvh_unit_m, topo, known))  # fmt: skip
    check_outputs(tasks, outdir)
    return tasks


def check_outputs(tasks: Sequence[CleanTask], outdir: Path) -> None:
    """:class:`ConfigError` before any work when an output would replace an input, two inputs
    would make one output, or an output exists that an earlier ``clean`` of this folder did not
    make (it is not in the folder's manifest): no run writes over a file it did not make."""
    sources = {t.src for t in tasks}
    made = Manifest(outdir.resolve()).made if outdir.exists() else set()
    seen: dict[str, str] = {}
    for t in tasks:
        if t.dst in sources:
            raise ConfigError(f"{t.dst} is an input: cleaning it would replace it",
                              parameter="output")  # fmt: skip
        if t.dst in seen:
            raise ConfigError(f"{seen[t.dst]} and {t.src} would both be written to {t.dst}",
                              parameter="output")  # fmt: skip
        seen[t.dst] = t.src
        if t.dst not in made and Path(t.dst).exists():
            raise ConfigError(f"{t.dst} exists and no earlier clean of {outdir} made it: move it "
                              "or choose another output folder", parameter="output")  # fmt: skip


def _readable(p: Path) -> bool:
    name = p.name.lower()
    return any(name.endswith(e) for e in _EXTENSIONS) and not name.startswith(".")


def _ends_a_line(path: Path) -> bool:
    """Whether ``path`` is empty or ends with a newline."""
    with open(path, "rb") as f:
        if f.seek(0, os.SEEK_END) == 0:
            return True
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


#: the output named at the start of a manifest line that a crash cut short
_TORN_DST = re.compile(r'\{"dst": "((?:[^"\\]|\\.)*)"')


class Manifest:
    """``OUTDIR/.skelfix-clean.jsonl``: the finished outputs and what they were made from, one
    JSON line per file appended as it finishes (the last line about an output wins). Appending
    keeps a whole-dataset run linear: rewriting one record of 114,480 files (27 MB) every two
    seconds cost a core a tenth of its time. A line cut short by a crash is ignored (that file
    is made again)."""

    def __init__(self, outdir: Path) -> None:
        self.path = outdir / MANIFEST
        self.done: dict[str, Any] = {}
        #: every output a run of this folder wrote, also those whose line a crash cut short
        self.made: set[str] = set()
        if self.path.is_file():
            with open(self.path, "rb") as f:
                for line in f:
                    try:
                        entry = json.loads(line)
                        self.done[entry["dst"]] = entry["key"]
                        self.made.add(entry["dst"])
                    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError):
                        # a damaged line: that file is made again, and it is ours to replace
                        torn = _TORN_DST.match(line.decode("utf-8", "replace"))
                        if torn:
                            self.made.add(json.loads(f'"{torn.group(1)}"'))
        self._out: Any = None
        self._flushed_at = time.monotonic()

    def fresh(self, task: CleanTask) -> bool:
        return Path(task.dst).is_file() and self.done.get(task.dst) == task.key()

    def add(self, task: CleanTask) -> None:
        key = task.key()
        self.done[task.dst] = key
        if self._out is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            torn = self.path.is_file() and not _ends_a_line(self.path)
            self._out = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 (closed in save)
            if torn:
                self._out.write("\n")  # a torn last line: the next entry starts afresh
        self._out.write(json.dumps({"dst": task.dst, "key": key}) + "\n")
        if time.monotonic() - self._flushed_at > 1.0:
            self._out.flush()
            self._flushed_at = time.monotonic()

    def save(self) -> None:
        if self._out is not None:
            self._out.close()
            self._out = None


def run_tasks(
    tasks: Sequence[CleanTask],
    outdir: Path,
    *,
    jobs: int = 1,
    dask: str | Any | None = None,
    on_result: Callable[[FileResult], None] | None = None,
) -> list[FileResult]:
    """Every task, skipping those already done; results in the order they finish.

    ``jobs`` > 1: that many local worker processes; ``dask``: a scheduler address
    (``tcp://HOST:8786``) or a ``distributed.Client``."""
    outdir.mkdir(parents=True, exist_ok=True)
    manifest = Manifest(outdir)
    fresh = [manifest.fresh(t) for t in tasks]  # one stat of each input, not two
    todo = [t for t, done in zip(tasks, fresh, strict=True) if not done]
    results = [FileResult(t.src, t.dst, skipped=True)
               for t, done in zip(tasks, fresh, strict=True) if done]  # fmt: skip
    for r in results:
        if on_result:
            on_result(r)
    by_dst = {t.dst: t for t in todo}
    try:
        for r in _results(todo, jobs, dask):
            if r.error is None:
                manifest.add(by_dst[r.dst])
            results.append(r)
            if on_result:
                on_result(r)
    finally:
        manifest.save()
    return results


def _results(todo: Sequence[CleanTask], jobs: int, dask: str | Any | None) -> Iterator[FileResult]:
    chunks = [list(todo[i : i + CHUNK]) for i in range(0, len(todo), CHUNK)]
    if dask is not None:
        yield from _on_dask(chunks, dask)
    elif jobs <= 1:
        for c in chunks:
            yield from clean_files(c)
    else:
        import multiprocessing

        # forkserver: workers do not inherit this process's threads (a progress bar's).
        ctx = multiprocessing.get_context("forkserver")
        # The server imports skelfix once and each worker is forked from it with it imported,
        # instead of every worker importing numpy, numba and skelfix for itself.
        ctx.set_forkserver_preload([__name__])
        with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
            pending: set[Future[list[FileResult]]] = set()
            queue = iter(chunks)
            for c in queue:  # a bounded window: 2 chunks per worker in flight
                pending.add(pool.submit(clean_files, c))
                if len(pending) >= 2 * jobs:
                    break
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    yield from f.result()
                    nxt = next(queue, None)
                    if nxt is not None:
                        pending.add(pool.submit(clean_files, nxt))


def _on_dask(chunks: list[list[CleanTask]], dask: str | Any) -> Iterator[FileResult]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise MissingExtraError(
            "--dask needs dask.distributed: pip install 'skelfix[scale]'"
        ) from None
    client = Client(dask) if isinstance(dask, str) else dask  # type: ignore[no-untyped-call]
    try:
        futures = client.map(clean_files, chunks, pure=False)
        for f in as_completed(futures):  # type: ignore[no-untyped-call]
            yield from f.result()
    finally:
        if isinstance(dask, str):
            client.close()


def summary(results: Sequence[FileResult], wall_s: float) -> dict[str, Any]:
    """Files, frames, rates and failures (with their reasons), as ``--report`` writes it."""
    done = [r for r in results if not r.skipped and r.error is None]
    failed = [r for r in results if r.error is not None]
    body_frames = sum(r.body_frames for r in done)
    return {
        "files": len(results), "cleaned": len(done),
        "skipped": sum(r.skipped for r in results), "failed": len(failed),
        "frames": sum(r.frames for r in done), "body_frames": body_frames,
        "wall_s": round(wall_s, 3),
        "files_per_s": round(len(done) / wall_s, 2) if wall_s > 0 else None,
        "body_frames_per_s": round(body_frames / wall_s, 1) if wall_s > 0 else None,
        "failures": [{"file": r.src, "reason": r.error} for r in failed],
        "results": [asdict(r) for r in results],
    }  # fmt: skip
