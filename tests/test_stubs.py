"""The type stubs track the binding: every public name of ddmr_env._core, and of its
classes, has its entry in ddmr_env/_core.pyi (and nothing stale is left there)."""

import ast
import os

import ddmr_env
from ddmr_env import _core

PYI = os.path.join(os.path.dirname(ddmr_env.__file__), "_core.pyi")


def _stub_names():
    tree = ast.parse(open(PYI).read())
    funcs, classes = set(), {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            funcs.add(node.name)
        elif isinstance(node, ast.ClassDef):
            classes[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        elif isinstance(node, ast.AnnAssign):
            funcs.add(node.target.id)
    return funcs, classes


def _public(obj):
    return {n for n in dir(obj) if not n.startswith("_")}


def test_module_level_names_have_stubs():
    funcs, classes = _stub_names()
    runtime = {n for n in _public(_core) if not isinstance(getattr(_core, n), type)}
    runtime.add("__version__")
    assert runtime - funcs == set(), "functions missing from _core.pyi"
    assert (funcs - {"__version__"}) - runtime == set(), "stale functions in _core.pyi"
    runtime_classes = {n for n in _public(_core) if isinstance(getattr(_core, n), type)}
    assert runtime_classes == set(classes), "classes differ between _core and _core.pyi"


def test_class_members_have_stubs():
    _, classes = _stub_names()
    for name, members in classes.items():
        cls = getattr(_core, name)
        runtime = _public(cls)
        assert runtime - members == set(), f"{name}: members missing from _core.pyi"
        assert {m for m in members if not m.startswith("_")} - runtime == set(), f"{name}: stale members in _core.pyi"
        for dunder in ("__getstate__", "__setstate__"):
            if hasattr(cls, dunder) and dunder in cls.__dict__:
                assert dunder in members, f"{name}.{dunder} missing from _core.pyi"


def test_stub_docstrings_match_the_binding():
    tree = ast.parse(open(PYI).read())
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            cls = getattr(_core, node.name)
            for fn in node.body:
                if isinstance(fn, ast.FunctionDef) and ast.get_docstring(fn) and not fn.name.startswith("__"):
                    runtime_doc = (getattr(cls, fn.name).__doc__ or "").strip()
                    stub_doc = ast.get_docstring(fn).strip()
                    assert " ".join(stub_doc.split()) in " ".join(runtime_doc.split()), f"{node.name}.{fn.name}"
        elif isinstance(node, ast.FunctionDef) and ast.get_docstring(node):
            runtime_doc = (getattr(_core, node.name).__doc__ or "").strip()
            assert " ".join(ast.get_docstring(node).split()) in " ".join(runtime_doc.split()), node.name
