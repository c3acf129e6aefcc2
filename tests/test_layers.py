"""The package's layers: conf -> config -> model -> (engine | draw, one museum frame drawn) ->
(jobs | env, the museum as an environment) -> (app | report | exiting, how a command line's process
ends) -> entry points. Every import (lazy ones included) points down or stays inside its own package, and the
module graph has no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent / "museum_lab"
RANK = {"config": 0, "model": 1, "engine": 2, "draw": 2, "jobs": 3, "env": 3, "policies": 3, "app": 4, "report": 4,
        "exiting": 4}
ENTRY = 5  # __main__ and the `python -m museum_lab.X` shims, bench


def modules():
    out = {}
    for path in ROOT.rglob("*.py"):
        if ".numba_cache" in path.parts:
            continue
        parts = ("museum_lab",) + path.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def imports(name: str, path: Path, known) -> set:
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            stem = ".".join(base + ([node.module] if node.module else []))
            targets = [f"{stem}.{a.name}" if f"{stem}.{a.name}" in known else stem for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in known and t != name}
    return found


def stage(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else "museum_lab"


def rank(name: str) -> int:
    if name == "museum_lab":
        return -1  # the package's __init__: a version string, imported by anyone
    return RANK.get(stage(name), ENTRY)


GRAPH = {n: imports(n, p, set(modules())) for n, p in modules().items()}


def test_the_graph_sees_the_stages():
    assert {stage(n) for n in GRAPH} >= set(RANK), "a stage package is missing: the test would pass vacuously"
    assert any(GRAPH[n] for n in GRAPH if stage(n) == "engine"), "no import was parsed"


@pytest.mark.parametrize("name", sorted(GRAPH))
def test_imports_point_down_the_layers(name):
    up = [t for t in GRAPH[name]
          if stage(t) != stage(name) and rank(t) >= rank(name) and rank(t) != -1]
    assert not up, f"{name} imports {up}: a lower stage must not reach up (or across, app <-> report)"


def test_no_import_cycles():
    def reach(a, seen):
        for b in GRAPH[a]:
            if b not in seen:
                seen.add(b)
                reach(b, seen)
        return seen

    cycles = sorted({tuple(sorted((a, b))) for a in GRAPH for b in GRAPH[a] if a in reach(b, set())})
    assert not cycles, f"modules that import each other (directly or through others): {cycles}"


def test_a_violation_would_be_caught(tmp_path):
    """The check itself: an upward import in a model module is reported."""
    bad = tmp_path / "rules.py"
    bad.write_text("from ..engine import kernel\n")
    found = imports("museum_lab.model.rules", bad, {"museum_lab.engine.kernel", "museum_lab.engine"})
    assert found == {"museum_lab.engine.kernel"} and rank("museum_lab.engine.kernel") > rank("museum_lab.model.rules")


def test_docs_architecture_names_every_module():
    """docs/architecture.md is the map a maintainer reads first: a module it does not name is lost."""
    import re

    doc = (ROOT.parent / "docs" / "architecture.md").read_text()
    entry = set(re.search(r"`museum_lab/\{([^}]*)\}\.py`", doc).group(1).split(","))
    unnamed = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT)
        if path.name == "__init__.py" or ".numba_cache" in rel.parts:
            continue
        named = (f"`{path.name}`" in doc or f"`{rel}`" in doc or f"`museum_lab/{rel}`" in doc or (len(rel.parts) == 1 and path.stem in entry)
                 or (rel.parts[0] == "bench" and "`bench/`" in doc))
        if not named:
            unnamed.append(str(rel))
    assert unnamed == []
