"""The Python interface documents itself at runtime (``help()``, Jupyter's ``?``, Sphinx), and
its stubs say the same as the extension module: same docstrings, same signatures."""

from __future__ import annotations

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import selfmotion
from selfmotion import _native

STUB = Path(selfmotion.__file__).with_name("_native.pyi")


def stub_docs() -> dict[str, str]:
    """Every docstring of the stub, by dotted name (``Session.step``)."""
    tree = ast.parse(STUB.read_text())
    docs: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            doc = ast.get_docstring(node)
            if doc:
                docs[node.name] = doc
        if isinstance(node, ast.ClassDef):
            for member in node.body:
                if isinstance(member, ast.FunctionDef):
                    doc = ast.get_docstring(member)
                    if doc:
                        docs[f"{node.name}.{member.name}"] = doc
    return docs


def runtime_items() -> dict[str, object]:
    """Every public class, method, property and function of the extension module."""
    items: dict[str, object] = {}
    for name, obj in vars(_native).items():
        if name.startswith("_") and name not in ("__version__",):
            continue
        if inspect.isclass(obj):
            items[name] = obj
            for attr in vars(obj):
                if not attr.startswith("_") or attr in ("__enter__", "__exit__"):
                    items[f"{name}.{attr}"] = getattr(obj, attr)
        elif callable(obj):
            items[name] = obj
    return items


def test_every_public_class_method_property_and_function_has_a_runtime_docstring() -> None:
    missing = [name for name, obj in runtime_items().items() if not (getattr(obj, "__doc__", None) or "").strip()]
    assert missing == []


def test_runtime_docstrings_are_the_stubs_docstrings() -> None:
    stubs = stub_docs()
    runtime = runtime_items()
    assert sorted(set(runtime) - set(stubs)) == []
    for name, doc in stubs.items():
        obj = runtime[name]
        assert inspect.cleandoc(obj.__doc__ or "") == doc, name


def test_help_shows_the_constructor_arguments_and_their_defaults() -> None:
    text = pydoc_text(selfmotion.Session)
    assert "record_every=1" in text
    assert "config_toml: the same as text." in text
    assert str(inspect.signature(selfmotion.Hand)) == (
        "(position=None, orientation=None, trigger=0.0, grip=0.0, buttons=0, tracked=True)"
    )
    assert str(inspect.signature(selfmotion.Kinematics.from_urdf)) == (
        "(path, base='link_0', tip='link_ee', groups=None)"
    )


def pydoc_text(obj: object) -> str:
    import pydoc

    return pydoc.render_doc(obj, renderer=pydoc.plaintext)


USER_CODE = '''
import numpy as np
import selfmotion
from selfmotion.types import FloatArray, Mode

kin = selfmotion.Kinematics.iiwa7()
q: FloatArray = np.zeros(kin.dof)
pose: FloatArray = kin.fk(q)
names: list[str] = kin.joint_names
with selfmotion.Session() as s:
    s.step()
    state = s.step(selfmotion.Hand(position=[0.5, 0.0, 0.5], trigger=1.0))
    mode: Mode = state.mode
    status: str = state.status
    joints: list[str] = state.joint_status
    fb = s.feedback()
    if fb is not None:
        colors: list[str] = fb.colors
        pulse = fb.haptic
        side: str = pulse[0] if pulse else "none"
'''


def test_natural_user_code_passes_mypy_strict(tmp_path: Path) -> None:
    path = tmp_path / "user_code.py"
    path.write_text(USER_CODE)
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", str(path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.parametrize("name", ["fk", "jacobian", "group_vectors"])
def test_kinematics_methods_show_their_signature(name: str) -> None:
    assert str(inspect.signature(getattr(selfmotion.Kinematics, name))) == "(self, /, q)"
