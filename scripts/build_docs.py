"""The documentation site: the example notebooks executed, then Sphinx, failing on any warning.

    python scripts/build_docs.py [OUT] [--executed DIR]

writes the site to OUT/html (default OUT: site-build). The notebooks of examples/ are
executed with nbclient into OUT/stage/docs/examples, in a copy of docs/ and of the README it
includes, and Sphinx renders their outputs; with --executed, the already executed notebooks
of DIR are used instead (the tests execute each notebook once and build the site from those).
The tests import
:func:`execute_notebook` from here, so that the notebooks run the same way everywhere.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import shutil
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
DOCS = ROOT / "docs"
# generous against a loaded 2-core machine; every cell takes seconds
CELL_TIMEOUT = 300


def notebooks() -> list[pathlib.Path]:
    """The example notebooks, in name order."""
    return sorted(EXAMPLES.glob("*.ipynb"))


def environment() -> dict[str, str]:
    """This process's environment with PYTHONPATH made absolute: the kernel runs in the
    notebook's folder and Sphinx wherever it is started, where a relative ``python`` finds
    nothing."""
    env = dict(os.environ)
    if env.get("PYTHONPATH"):
        parts = env["PYTHONPATH"].split(os.pathsep)
        env["PYTHONPATH"] = os.pathsep.join(str(pathlib.Path(p).resolve()) for p in parts if p)
    return env


def kernel_environment() -> dict[str, str]:
    """The notebook kernel's environment: :func:`environment` with matplotlib's inline
    backend, so that figures reach the outputs even when the caller draws off-screen
    (``MPLBACKEND=Agg``)."""
    return {**environment(), "MPLBACKEND": "module://matplotlib_inline.backend_inline"}


def execute_notebook(path: pathlib.Path, out: pathlib.Path) -> float:
    """Executes the notebook ``path`` in a fresh ``python3`` kernel, in its own folder, and
    writes it with its outputs to ``out``; returns the seconds it took. A cell that raises
    raises ``nbclient.exceptions.CellExecutionError`` naming the cell."""
    import nbformat
    from nbclient import NotebookClient

    notebook = nbformat.read(path, as_version=4)
    client = NotebookClient(
        notebook,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
    )
    start = time.perf_counter()
    client.execute(env=kernel_environment())
    seconds = time.perf_counter() - start
    out.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(notebook, out)
    return seconds


def stage(folder: pathlib.Path, executed: pathlib.Path | None) -> pathlib.Path:
    """Lays out the repository's part that the site is made of under ``folder`` and returns
    Sphinx's source folder, ``folder/docs``: docs/ (without its configuration, which Sphinx
    reads from docs/ itself), the README beside it, as the home page includes it, and the
    executed notebooks in docs/examples/."""
    if folder.exists():
        shutil.rmtree(folder)
    source = folder / "docs"
    shutil.copytree(DOCS, source, ignore=shutil.ignore_patterns("conf.py", "__pycache__"))
    shutil.copyfile(ROOT / "README.md", folder / "README.md")
    for path in notebooks():
        target = source / "examples" / path.name
        if executed is None:
            seconds = execute_notebook(path, target)
            print(f"executed {path.relative_to(ROOT)} in {seconds:.1f} s", flush=True)
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(executed / path.name, target)
    return source


def build(out: pathlib.Path, executed: pathlib.Path | None = None) -> int:
    """Stages the sources under ``out/stage`` and builds the HTML site into ``out/html``
    with every warning an error (``-W``) and every unresolved reference a warning
    (``-n``); returns Sphinx's exit status."""
    source = stage(out / "stage", executed)
    command = [sys.executable, "-m", "sphinx", "-W", "-n", "--keep-going", "-b", "html"]
    command += ["-c", str(DOCS), "-d", str(out / "doctrees"), str(source), str(out / "html")]
    return subprocess.run(command, check=False, env=environment()).returncode


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default=str(ROOT / "site-build"), type=pathlib.Path)
    parser.add_argument("--executed", type=pathlib.Path, help="already executed notebooks")
    args = parser.parse_args(argv)
    status = build(args.out.resolve(), args.executed)
    if status == 0:
        print(f"site: {args.out / 'html' / 'index.html'}")
    return status


if __name__ == "__main__":
    sys.exit(main())
