"""The public surface is what it claims: the extension's stub matches the compiled module, each
package's ``__all__`` lists exactly what it imports publicly, and every public callable has a
docstring."""

from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path

import pytest

import masi_fast
from masi_fast import _masi_fast

PKG = Path(masi_fast.__file__).parent


def _stub() -> ast.Module:
    return ast.parse((PKG / "_masi_fast.pyi").read_text())


def _stub_functions() -> dict[str, list[str]]:
    """Function name -> parameter names, from the stub's top-level ``def``s."""
    out = {}
    for node in _stub().body:
        if isinstance(node, ast.FunctionDef):
            args = node.args
            out[node.name] = [a.arg for a in (*args.posonlyargs, *args.args, *args.kwonlyargs)]
    return out


def _stub_classes() -> dict[str, dict[str, list[str]]]:
    """Class name -> {method or property name: parameter names}, from the stub's classes."""
    out = {}
    for node in _stub().body:
        if isinstance(node, ast.ClassDef):
            out[node.name] = {
                f.name: [a.arg for a in (*f.args.posonlyargs, *f.args.args, *f.args.kwonlyargs)]
                for f in node.body
                if isinstance(f, ast.FunctionDef)
            }
    return out


def _stub_constants() -> set[str]:
    return {
        node.target.id
        for node in _stub().body
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
    }


def _compiled_public() -> dict[str, object]:
    return {name: getattr(_masi_fast, name) for name in dir(_masi_fast) if not name.startswith("_")}


def test_stub_lists_exactly_the_compiled_functions():
    compiled = {n for n, v in _compiled_public().items() if callable(v) and not inspect.isclass(v)}
    assert set(_stub_functions()) == compiled


def test_stub_lists_exactly_the_compiled_classes_and_members():
    compiled = {n: v for n, v in _compiled_public().items() if inspect.isclass(v)}
    assert set(_stub_classes()) == set(compiled)
    for name, members in _stub_classes().items():
        cls = compiled[name]
        public = {m for m in vars(cls) if not m.startswith("_")}
        assert set(members) == public | ({"__new__", "__len__"} & set(vars(cls))), name
        for member, params in members.items():
            obj = getattr(cls, member)
            if isinstance(obj, property) or inspect.isgetsetdescriptor(obj):
                assert params == ["self"], (name, member)
            elif member == "__new__":
                assert params[1:] == list(inspect.signature(cls).parameters), name
            elif member != "__len__":
                # Methods: pyo3's text signature names the receiver "$self".
                assert params[1:] == list(inspect.signature(obj).parameters)[1:], member


def test_stub_lists_exactly_the_compiled_constants():
    compiled = {n for n, v in _compiled_public().items() if not callable(v)}
    assert _stub_constants() == compiled
    assert _masi_fast.IMPOSSIBLE == masi_fast.IMPOSSIBLE == 10


@pytest.mark.parametrize("name", sorted(_stub_functions()))
def test_stub_parameters_match_the_compiled_signature(name):
    # pyo3 sets __text_signature__ from #[pyo3(signature = ...)] / the Rust parameter names.
    params = list(inspect.signature(getattr(_masi_fast, name)).parameters)
    assert _stub_functions()[name] == params


def _public_imports(module_file: Path) -> set[str]:
    """Names bound by the module's top-level imports that do not start with an underscore."""
    names = set()
    for node in ast.parse(module_file.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module != "__future__":
            names |= {a.asname or a.name for a in node.names}
        elif isinstance(node, ast.Import):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return {n for n in names if not n.startswith("_")}


@pytest.mark.parametrize("module", ["masi_fast", "masi_fast.reference"])
def test_all_is_exactly_the_public_imports(module):
    mod = importlib.import_module(module)
    assert len(mod.__all__) == len(set(mod.__all__)), "duplicates in __all__"
    assert set(mod.__all__) == _public_imports(Path(mod.__file__))
    for name in mod.__all__:
        assert hasattr(mod, name)


@pytest.mark.parametrize(
    "module", ["masi_fast", "masi_fast.reference", "masi_model.stream", "masi_model.replay"]
)
def test_every_public_callable_has_a_docstring(module):
    mod = importlib.import_module(module)

    def own_doc(name: str) -> str:
        obj = getattr(mod, name)
        # A class's own docstring (getdoc would inherit object's; dataclasses invent
        # "Name(field, ...)" when there is none).
        doc = (obj.__dict__.get("__doc__") if inspect.isclass(obj) else obj.__doc__) or ""
        return "" if doc.startswith(f"{name}(") else doc.strip()

    missing = [
        name
        for name in mod.__all__
        if (inspect.isfunction(getattr(mod, name)) or inspect.isclass(getattr(mod, name)))
        and not own_doc(name)
    ]
    assert not missing, f"no docstring: {missing}"
    assert (mod.__doc__ or "").strip()
