"""The example notebooks run in a fresh Jupyter kernel (nbclient), as the site build runs
them: every cell runs and none raises, none prints to stderr (a warning is a defect of the
example), and each notebook shows its figures."""

from __future__ import annotations

import pytest

from conftest import build_docs

NOTEBOOKS = build_docs.notebooks()


def test_the_examples_are_the_four_of_the_site():
    names = {path.stem for path in NOTEBOOKS}
    assert names == {"paper_example", "networkx_and_control", "campaign", "communication"}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_the_example_runs_and_shows_its_figures(path, executed_examples):
    import nbformat

    out, _ = executed_examples.run(path)  # a cell that raises fails here, naming the cell
    code = [cell for cell in nbformat.read(out, as_version=4).cells if cell.cell_type == "code"]
    assert code and all(cell.execution_count for cell in code), "every code cell ran"
    outputs = [output for cell in code for output in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    stderr = [o.text for o in outputs if o.output_type == "stream" and o.name == "stderr"]
    assert not stderr, stderr
    figures = [o for o in outputs if "image/png" in o.get("data", {})]
    assert figures, f"{path.name} shows no figure"
