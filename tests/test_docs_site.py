"""The documentation site builds from the repository with no warning (Sphinx's -W -n: a
broken reference fails it), and holds the guide, the API reference of every public module
and the three examples with their outputs."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

import pytest

import bearingrs as br

from conftest import build_docs, require

ROOT = pathlib.Path(__file__).resolve().parent.parent
GUIDE = sorted(p.stem for p in (ROOT / "docs").glob("*.md") if p.stem != "index")
MODULES = [p.stem for p in sorted((ROOT / "docs" / "api").glob("*.rst"))]
# one object each module page must document, under its public module's name
DOCUMENTED = {
    "formation": "Formation",
    "leader": "LeaderSystem",
    "models": "SeedPlanar",
    "scenario": "Scenario",
    "result": "Result",
    "report": "Certificate",
    "campaign": "sweep",
    "ensemble": "EnsembleResult",
    "events": "min_distance_below",
    "communication": "Communication",
    "falsification": "falsify",
    "sets": "Box",
    "design": "select_leaders",
    "plotting": "plot_min_distance",
    "errors": "InvalidInput",
    "formations": "lattice_2d",
    "scenarios": "seed_example",
    "scenario_file": "load",
    "html_report": "write",
    "reference": "simulate",
}


@pytest.fixture(scope="module")
def site(executed_examples, tmp_path_factory):
    for module in ("sphinx", "myst_nb", "numpydoc", "furo"):
        require(module, 'the docs extra: pip install ".[docs]"')
    for path in build_docs.notebooks():
        executed_examples.run(path)
    out = tmp_path_factory.mktemp("site")
    command = [sys.executable, str(ROOT / "scripts" / "build_docs.py"), str(out)]
    command += ["--executed", str(executed_examples.folder)]
    build = subprocess.run(
        command, capture_output=True, text=True, env=build_docs.environment(), check=False
    )
    return build, out / "html"


def test_the_site_builds_without_a_warning(site):
    build, html = site
    log = build.stdout + build.stderr
    assert build.returncode == 0, log[-5000:]
    assert "WARNING" not in log and "ERROR" not in log, log[-5000:]
    assert (html / "index.html").exists()


def test_the_site_has_the_guide_and_the_readme(site):
    _, html = site
    assert GUIDE and all((html / f"{page}.html").exists() for page in GUIDE), GUIDE
    index = (html / "index.html").read_text()
    assert "On a fresh machine, from a checkout" in index  # the README is the home page
    for page in GUIDE:
        assert f'href="{page}.html"' in index, f"{page} is not in the navigation"


def test_the_api_reference_documents_every_public_module(site):
    _, html = site
    assert set(DOCUMENTED) <= set(MODULES) and "bearingrs" in MODULES
    for module, name in DOCUMENTED.items():
        page = (html / "api" / f"{module}.html").read_text()
        assert f'id="bearingrs.{module}.{name}"' in page, (module, name)
    # the top-level page names every public name and links each object to its page
    top = (html / "api" / "bearingrs.html").read_text()
    text = re.sub(r"<[^>]+>", "", top)
    missing = [n for n in br.__all__ if not n.startswith("__") and n not in text]
    assert not missing, missing
    assert 'href="scenario.html#bearingrs.scenario.Scenario"' in top


@pytest.mark.parametrize("name", ["paper_example", "networkx_and_control", "campaign"])
def test_each_example_page_shows_its_outputs(site, name):
    _, html = site
    page = (html / "examples" / f"{name}.html").read_text()
    assert "<img" in page, "its figures"
    assert 'class="cell_output' in page, "its printed outputs"
    for src in re.findall(r'<img[^>]+src="([^"]+)"', page):
        if not src.startswith("data:"):
            assert (html / "examples" / src).resolve().exists(), src
