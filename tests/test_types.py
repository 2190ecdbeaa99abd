"""Types a user's checker sees: ``mypy --strict`` passes on every Python example of the
README and docs/ and on the example notebooks' code, as a user would run it on code that
uses bearingrs."""

from __future__ import annotations

import json
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
SOURCES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_examples_pass_mypy_strict(tmp_path):
    written = []
    for source in SOURCES:
        blocks = re.findall(r"```python\n(.*?)```", source.read_text(), re.S)
        if blocks:
            path = tmp_path / f"example_{source.stem.replace('-', '_')}.py"
            path.write_text("\n".join(blocks))
            written.append(path)
    assert written, "the README has examples"
    for notebook in sorted((ROOT / "examples").glob("*.ipynb")):
        cells = json.loads(notebook.read_text())["cells"]
        code = ["".join(c["source"]) for c in cells if c["cell_type"] == "code"]
        path = tmp_path / f"notebook_{notebook.stem}.py"
        path.write_text("\n\n".join(code) + "\n")
        written.append(path)
    # the package as a user has it: errors inside it are its own business (silent), what
    # the examples see of it is checked strictly
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--strict",
            "--follow-imports=silent",
            "--no-incremental",
            # the notebooks use pandas, networkx and python-control, which ship no types
            "--ignore-missing-imports",
            *map(str, written),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_public_attributes_are_declared():
    import typing

    import bearingrs as br
    from bearingrs.report import Certificate

    hints = typing.get_type_hints(br.Result)
    for name in ("t", "q", "position_error", "min_distance", "V1", "V2", "theta_hat"):
        assert name in hints, name
    cert = typing.get_type_hints(Certificate)
    assert cert["paper_holds"] is bool and cert["D_bar"] is float
    for cls, names in (
        (br.Scenario, ("formation", "leader", "models", "controller", "initial", "settings")),
        (br.Settings, ("t_final", "dt", "sample_every", "safety_distance")),
        (br.LeaderSystem, ("S", "F", "eta0")),
    ):
        assert set(names) <= set(typing.get_type_hints(cls)), cls
