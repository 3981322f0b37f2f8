"""The import graph of the ``ddmr_env`` package, and the module graph of the Rust crate
``ddmr``, have no cycles.

Every ``import`` and ``from ... import`` of a ``ddmr_env`` module by another is an edge,
wherever it stands: at the top, inside a function (a lazy import still ties the two
modules together) or under ``if TYPE_CHECKING:``. The modules are read with ``ast``, not
imported, so the test sees every edge whether or not its branch runs. Importing a
submodule also runs its package's ``__init__``; that implicit step is not an edge (every
module would then be in a cycle with ``ddmr_env/__init__.py``), an explicit
``import ddmr_env`` is.

For the crate (``src/``), a node is a top-level module (a file ``src/x.rs`` or a folder
``src/x/``) and an edge is a ``crate::x...`` path in code, comments and doc links left
out; references between a folder module and its own children (``super::``) stay inside
one node, and ``src/python/`` (the bindings, which use everything and are used by
nothing) is left out.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Dict, List, Optional, Set

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "ddmr_env"
SRC = ROOT / "src"


def module_names(pkg: Path = PKG) -> Dict[str, Path]:
    """Module name -> file, for every ``.py`` of the package and every stub-only module
    (``_core.pyi``: the compiled extension)."""
    out: Dict[str, Path] = {}
    for path in sorted(pkg.rglob("*.py")) + sorted(pkg.rglob("*.pyi")):
        parts = path.relative_to(pkg.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.setdefault(".".join(parts), path)
    return out


def imports_of(name: str, path: Path, known: Set[str]) -> Set[str]:
    """The package's modules that module ``name`` (file ``path``) imports."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.stem == "__init__" else name.rpartition(".")[0]
    out: Set[str] = set()

    def nearest(mod: str) -> Optional[str]:
        # `import ddmr_env.a.b` imports ddmr_env.a.b if it is a module, else its package
        while mod and mod not in known:
            mod = mod.rpartition(".")[0]
        return mod or None

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = nearest(alias.name)
                if target is not None:
                    out.add(target)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for alias in node.names:
                sub = f"{mod}.{alias.name}"  # `from . import render`: the module render
                target = sub if sub in known else nearest(mod)
                if target is not None:
                    out.add(target)
    out.discard(name)
    return out


def import_graph(pkg: Path = PKG) -> Dict[str, Set[str]]:
    known = module_names(pkg)
    return {name: imports_of(name, path, set(known)) for name, path in known.items()}


def find_cycle(graph: Dict[str, Set[str]]) -> Optional[List[str]]:
    """One cycle of ``graph`` as [a, b, ..., a], or None (depth-first search)."""
    state: Dict[str, int] = {}  # 1: on the current path, 2: done
    path: List[str] = []

    def visit(n: str) -> Optional[List[str]]:
        state[n] = 1
        path.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return path[path.index(m) :] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        path.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def test_the_graph_sees_every_kind_of_import():
    """The parser finds what the cycle check relies on: top-level, relative, inside a
    function, under TYPE_CHECKING, and the compiled module."""
    graph = import_graph()
    assert "ddmr_env._core" in graph["ddmr_env"]  # `from . import _core` in __init__
    assert "ddmr_env.env" in graph["ddmr_env.vector"]  # top level, relative
    assert "ddmr_env.render" in graph["ddmr_env.env"]  # inside DDMRFaultEnv.render
    assert "ddmr_env" in graph["ddmr_env.demo"]  # `import ddmr_env` inside main()
    assert "ddmr_env._suggest" in graph["ddmr_env.baselines"]  # `from .._suggest import`


@pytest.mark.parametrize(
    "graph, cycle",
    [
        ({"a": {"b"}, "b": {"c"}, "c": set()}, None),
        ({"a": {"b"}, "b": {"a"}}, ["a", "b", "a"]),
        ({"a": {"b"}, "b": {"c"}, "c": {"b"}}, ["b", "c", "b"]),
    ],
)
def test_find_cycle(graph, cycle):
    assert find_cycle(graph) == cycle


def test_a_planted_cycle_is_found(tmp_path):
    """A package whose render imports _engine under TYPE_CHECKING and whose _engine
    imports render inside a function: the cycle the package used to have."""
    pkg = tmp_path / "ddmr_env"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from . import _engine\n")
    (pkg / "render.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ._engine import E\n")
    (pkg / "_engine.py").write_text("def f():\n    from .render import R\n")
    assert find_cycle(import_graph(pkg)) == ["ddmr_env._engine", "ddmr_env.render", "ddmr_env._engine"]


def rust_module_graph(src: Path = SRC) -> Dict[str, Set[str]]:
    """Top-level module of the crate -> the top-level modules its code names as
    ``crate::module``."""
    graph: Dict[str, Set[str]] = {}
    tops = {p.stem for p in src.glob("*.rs")} | {p.name for p in src.iterdir() if p.is_dir()}
    tops -= {"lib", "python"}
    for path in sorted(src.rglob("*.rs")):
        top = path.relative_to(src).parts[0].removesuffix(".rs")
        if top not in tops:
            continue
        code = re.sub(r"//[^\n]*", "", path.read_text(encoding="utf-8"))  # comments, doc links
        names = set(re.findall(r"\bcrate::([a-z_][a-z0-9_]*)", code))
        graph.setdefault(top, set()).update(n for n in names if n in tops and n != top)
    return graph


@pytest.mark.parametrize("where, graph_of", [("ddmr_env", import_graph), ("src/", rust_module_graph)])
def test_no_import_cycle(where, graph_of):
    cycle = find_cycle(graph_of())
    assert cycle is None, f"import cycle in {where}: " + " -> ".join(cycle or [])


def test_the_rust_graph_sees_the_crate_paths():
    graph = rust_module_graph()
    assert {"sim", "batch", "simd", "elementary", "plan"} <= set(graph)
    assert "simd" in graph["elementary"]  # use crate::simd::Real
    assert "env" in graph["batch"]  # use crate::env::Env
    assert "sim" in graph["plan"]  # from the folder's files (src/plan/*.rs)


def test_a_planted_rust_cycle_is_found(tmp_path):
    (tmp_path / "lib.rs").write_text("pub mod a;\npub mod b;\n")
    (tmp_path / "a.rs").write_text("use crate::b::B;\nuse crate::c::C;\n")
    (tmp_path / "c.rs").write_text("/// Like [`crate::a::A`]: a doc link is no edge.\npub struct C; // crate::a\n")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "mod.rs").write_text("mod inner;\n")
    (tmp_path / "b" / "inner.rs").write_text("fn f() -> f64 { crate::a::g() }\n")
    graph = rust_module_graph(tmp_path)
    assert graph == {"a": {"b", "c"}, "b": {"a"}, "c": set()}
    assert find_cycle(graph) == ["a", "b", "a"]
