"""Typing and docs: the native module's stubs match it (mypy.stubtest), and every public name
has a docstring."""

from __future__ import annotations

import inspect
import subprocess
import sys

import phongtrace as pt
from conftest import ROOT


def test_stubtest_passes_on_the_native_module():
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "phongtrace._core"], capture_output=True, text=True,
                       timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Success" in r.stdout


def test_the_package_is_typed():
    assert (ROOT / "python" / "phongtrace" / "py.typed").exists()
    assert (ROOT / "python" / "phongtrace" / "_core.pyi").exists()


def test_every_public_name_has_a_docstring():
    missing = []
    for name in pt.__all__:
        value = getattr(pt, name)
        if not (inspect.isclass(value) or inspect.isfunction(value)):
            continue  # constants are documented by #: comments
        if not inspect.getdoc(value):
            missing.append(name)
        if inspect.isclass(value):
            for attr, member in vars(value).items():
                documented = inspect.isfunction(member) or isinstance(member, (property, classmethod))
                if attr.startswith("_") or not documented:
                    continue
                if not inspect.getdoc(member.__func__ if isinstance(member, classmethod) else member):
                    missing.append(f"{name}.{attr}")
    assert missing == []
