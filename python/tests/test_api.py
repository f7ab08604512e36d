"""The package's surface: every public name documented and in the type stubs; the wheel is abi3."""

import ast
import inspect
from pathlib import Path

import brakeblend as bb
from brakeblend import _brakeblend as native

STUB = Path(bb.__file__).with_name("_brakeblend.pyi")


def stub_names():
    tree = ast.parse(STUB.read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top.add(node.name)
        if isinstance(node, ast.ClassDef):
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        if isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
    return top, members


def test_every_public_name_is_documented_and_stubbed():
    top, members = stub_names()
    public = [n for n in dir(native) if not n.startswith("_")]
    assert {"Vehicle", "Cycle", "RunResult", "Comparison", "simulate", "stop", "compare", "solve"} <= set(public)
    for name in public:
        obj = getattr(native, name)
        assert name in top, f"{name} is not in {STUB.name}"
        if callable(obj):
            assert inspect.getdoc(obj), f"{name} has no docstring"
        if inspect.isclass(obj):
            for m in dir(obj):
                if m.startswith("_"):
                    continue
                assert m in members[name], f"{name}.{m} is not in {STUB.name}"
                assert inspect.getdoc(getattr(obj, m)), f"{name}.{m} has no docstring"
    assert set(bb.__all__) >= {n for n in public if n not in ("LIBRARY_VERSION",)}


def test_the_extension_is_the_stable_abi():
    assert Path(native.__file__).name.endswith(".abi3.so")
    assert bb.__version__ == bb.LIBRARY_VERSION
    assert bb.list_strategies() == ["friction", "parallel", "series", "nmpc", "nmpc-actuators", "nmpc-bbw"]
    assert bb.list_roads() == ["dry", "wet", "snow", "ice"]
