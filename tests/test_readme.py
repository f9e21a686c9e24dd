"""The README's Python code blocks run as written, and its set-up commands match .ci/run."""

from __future__ import annotations

import re

import pytest

from conftest import ROOT

README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"```python\n(.*?)```", README, flags=re.S)


def test_readme_has_python_examples():
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_block_runs(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(BLOCKS[index], f"README.md block {index}", "exec"), {"__name__": "__readme__"})


def test_ci_runs_the_readme_test_command():
    commands = re.findall(r"```sh\n(.*?)```", README, flags=re.S)
    assert commands[0].strip() == "pip install . && phongtrace render -o default.png"
    test_command = commands[1].strip()
    assert "pytest" in test_command and "cargo test" in test_command
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_command in ci  # .ci/run runs the README's test command verbatim, on a line of its own
