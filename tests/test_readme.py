"""The README's examples, and every Python example in docs/, run as written."""

from __future__ import annotations

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = [p for p in sorted((ROOT / "docs").glob("*.md")) if "```python\n" in p.read_text()]


def _run_blocks(path: pathlib.Path) -> dict:
    blocks = re.findall(r"```python\n(.*?)```", path.read_text(), re.S)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(path), "exec"), namespace)
    return namespace


def test_readme_python_example_runs():
    assert re.findall(r"```python\n(.*?)```", README.read_text(), re.S), "an example exists"
    namespace = _run_blocks(README)
    assert namespace["cert"].valid and namespace["cert"].paper_holds
    res = namespace["result"]
    assert res.position_error[-1].max() < 0.1 * res.position_error[0].max()


@pytest.mark.parametrize("path", DOCS, ids=[p.name for p in DOCS])
def test_docs_python_examples_run(path, tmp_path, monkeypatch):
    # examples that write files write them into a fresh folder
    monkeypatch.chdir(tmp_path)
    assert _run_blocks(path), f"{path.name}: its examples define nothing"
