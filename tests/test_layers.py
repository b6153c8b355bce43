"""The import graph points one way (the README's architecture): ``model <- methods <- pipeline``
with ``scene`` on ``model``; the edges (formats, sources, sinks, server, dataset, synth, bench,
cli) use the core and never the reverse; ground truth (``synth``) and the benchmark (``bench``)
are never imported by the core. Read from the source's own import statements, every one of
them, including those inside functions."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
CORE = {"model", "methods", "scene", "pipeline", "errors"}
#: what each part may import besides itself (a part's own modules are always allowed)
ALLOWED: dict[str, set[str]] = {
    "errors": {"model"},  # for type annotations only (TYPE_CHECKING)
    "model": {"errors"},
    "methods": {"model", "errors"},
    "scene": {"model", "errors"},
    "pipeline": {"model", "methods", "scene", "errors"},
    "formats": CORE,
    "synth": CORE,
    "address": {"errors"},
}
#: parts that nothing outside the benchmark and the command line may import
ONLY_FOR_BENCH_AND_CLI = {"bench", "synth"}
#: who may import ground truth: the parts that simulate or grade (never the method)
SYNTH_USERS = {"bench", "cli", "sources", "warm_up", "synth"}


def _part(module: str) -> str:
    """``skelfix.model.skeleton`` -> ``model``; ``skelfix`` (the public API) -> ``__init__``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports() -> list[tuple[str, str, int]]:
    """(importing module, imported skelfix module, line) for every import in ``src``."""
    out = []
    for path in sorted((SRC / "skelfix").rglob("*.py")):
        rel = path.relative_to(SRC).with_suffix("").parts
        module = ".".join(rel[:-1] if rel[-1] == "__init__" else rel)
        package = module if rel[-1] == "__init__" else module.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    target = ".".join([*base, *([node.module] if node.module else [])])
                else:
                    target = node.module or ""
                if target == "skelfix" or target.startswith("skelfix."):
                    # ``from skelfix import x`` imports the module x when x is one
                    for alias in node.names:
                        sub = f"{target}.{alias.name}"
                        is_module = (SRC / Path(*sub.split(".")).with_suffix(".py")).exists() or (
                            SRC / Path(*sub.split(".")) / "__init__.py").exists()  # fmt: skip
                        out.append((module, sub if is_module else target, node.lineno))
            elif isinstance(node, ast.Import):
                out += [(module, a.name, node.lineno) for a in node.names
                        if a.name.startswith("skelfix")]  # fmt: skip
    return out


IMPORTS = _imports()


def test_the_graph_is_read() -> None:
    assert len(IMPORTS) > 300
    assert ("skelfix.pipeline.live", "skelfix.methods", 1) not in IMPORTS  # lines are real
    assert any(a == "skelfix.pipeline.live" and b.startswith("skelfix.methods")
               for a, b, _ in IMPORTS)  # fmt: skip


def test_no_back_edges() -> None:
    bad = []
    for src, dst, line in IMPORTS:
        a, b = _part(src), _part(dst)
        if a == b:
            continue
        if a in ALLOWED and b not in ALLOWED[a]:
            bad.append(f"{src}:{line} imports {dst} ({a} may use {sorted(ALLOWED[a])})")
        if b in CORE or a in CORE:
            continue
        if b == "cli" and a != "__main__":
            bad.append(f"{src}:{line} imports the command line ({dst})")
    assert bad == []


@pytest.mark.parametrize("part", sorted(ONLY_FOR_BENCH_AND_CLI))
def test_ground_truth_and_the_bench_are_never_imported_by_the_core(part: str) -> None:
    users = {_part(s) for s, d, _ in IMPORTS if _part(d) == part and _part(s) != part}
    allowed = SYNTH_USERS if part == "synth" else {"cli"}
    assert users <= allowed, f"{part} imported by {sorted(users - allowed)}"


def test_the_method_never_imports_the_simulator_or_its_people() -> None:
    bad = [f"{s}:{line} -> {d}" for s, d, line in IMPORTS
           if _part(s) in CORE and _part(d) in ("synth", "bench")]  # fmt: skip
    assert bad == []
