"""``bearingrs report``: a scenario file in, one HTML page out, with the documented status."""

from __future__ import annotations

import pathlib
import re

from bearingrs import cli

ROOT = pathlib.Path(__file__).resolve().parent.parent
CERTIFIED = ROOT / "scenarios" / "seed_example_certified.toml"


def test_a_report_of_a_run_and_of_a_diverged_run(tmp_path, capsys):
    out = tmp_path / "report.html"
    code = cli.main(
        ["report", str(CERTIFIED), "--out", str(out), "--t-final", "0.5", "--quiet", "--no-gif"]
    )
    assert code == cli.EXIT_OK
    page = out.read_text()
    assert "Proposition 1 certificate" in page and "every assumption holds" in page
    assert "11 samples to t = 0.5" in page  # 500 steps, every 50th (the file's setting)
    assert len(re.findall(r'<img [^>]*src="data:image/png', page)) == 6
    diverged = tmp_path / "diverged.html"
    code = cli.main(
        [
            "report",
            str(CERTIFIED),
            "--out",
            str(diverged),
            "--t-final",
            "2",
            "--dt",
            "0.5",
            "--quiet",
            "--no-gif",
        ]
    )
    assert code == cli.EXIT_DIVERGED
    assert "samples to t = " in diverged.read_text()
    assert "diverged" in capsys.readouterr().err
    code = cli.main(
        [
            "report",
            str(CERTIFIED),
            "--out",
            str(tmp_path / "no" / "such" / "x.html"),
            "--t-final",
            "0.1",
            "--quiet",
            "--no-gif",
        ]
    )
    assert code == cli.EXIT_OUTPUT
