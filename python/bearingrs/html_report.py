"""One self-contained HTML page for a run: the scenario, the check of every assumption, the
Proposition 1 certificate with every term, the run's summary, every figure and the animation.

Everything is inside the file (figures as base64 data, no scripts, no fonts or styles from
elsewhere), so it opens offline in any browser and can be mailed or archived as it is.
"""

from __future__ import annotations

import base64
import html
import pathlib
import tempfile
from typing import Any

from ._html import heading, scenario_html, table
from .errors import InvalidInput, OutputError

#: Figure file (from :func:`bearingrs.plotting.save_figures`) to the title shown above it.
FIGURES = {
    "graph": "Graph and desired bearings",
    "formation_profile": "Formation over time",
    "position_errors": "Position errors |q_i - q*_i|",
    "min_distance": "Least inter-agent distance",
    "observer_states": "Observer states",
    "lyapunov": "Lyapunov functions V1 and V2",
    "formation": "Animation",
}

PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ font-family: sans-serif; margin: 24px; max-width: 1100px; color: #222; }}
h1 {{ font-size: 22px; }} h2 {{ font-size: 17px; margin-top: 28px; }}
pre {{ background: #f6f6f6; padding: 8px; overflow-x: auto; font-size: 12px; }}
figure {{ margin: 12px 0; }} figcaption {{ font-size: 13px; color: #555; }}
img {{ max-width: 100%; height: auto; border: 1px solid #eee; }}
</style>
</head>
<body>
<h1>{title}</h1>
{body}
</body>
</html>
"""


def _image(path: pathlib.Path, title: str, name: str) -> str:
    kind = "gif" if path.suffix == ".gif" else "png"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    width, height = _size(path)
    return (
        f'<figure id="figure-{name}"><figcaption>{html.escape(title)}</figcaption>'
        f'<img alt="{html.escape(title)}" data-name="{name}" width="{width}" height="{height}" '
        f'src="data:image/{kind};base64,{data}"/></figure>'
    )


def _size(path: pathlib.Path) -> tuple[int, int]:
    """Width and height in pixels of a PNG or GIF, from its header."""
    head = path.read_bytes()[:32]
    if head[:8] == b"\x89PNG\r\n\x1a\n":
        return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    if head[:6] in (b"GIF87a", b"GIF89a"):
        return int.from_bytes(head[6:8], "little"), int.from_bytes(head[8:10], "little")
    raise InvalidInput(f"{path}: not a PNG or GIF image")


def write(
    result: Any,
    path: Any,
    check: Any = None,
    certificate: Any = None,
    safety_distance: float | None = None,
    title: str | None = None,
    animation: bool = True,
) -> pathlib.Path:
    """Writes the report of ``result`` (which must carry its scenario) to ``path``.

    ``check`` and ``certificate`` default to the scenario's own
    (``scenario.certificate(safety_distance)``, with the scenario's settings' safety
    distance, or 0, when none is given)."""
    from . import plotting

    sc = result.scenario
    if sc is None:
        raise InvalidInput("result: carries no scenario; a report needs the scenario that ran")
    if safety_distance is None and sc.settings is not None:
        safety_distance = sc.settings.safety_distance
    if check is None:
        check = sc.check()
    if certificate is None:
        certificate = sc.certificate(0.0 if safety_distance is None else safety_distance)
    out = pathlib.Path(path)
    title = title or f"bearingrs report: {sc.formation.n} agents"
    parts = [
        "<h2>Scenario</h2>",
        scenario_html(sc, graph=False),  # the graph is among the figures below
        "<h2>Assumptions of the paper</h2>",
        check._repr_html_(),
        "<h2>Proposition 1 certificate</h2>",
        f'<pre id="certificate">{html.escape(str(certificate))}</pre>',
        "<h2>Run</h2>",
        heading(f"{len(result.t)} samples to t = {float(result.t[-1]):.6g}"),
        table([(k.replace("_", " "), v) for k, v in result.summary().items()]),
        "<h2>Figures</h2>",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        written = plotting.save_figures(
            result, tmp, safety_distance=safety_distance, certificate=certificate, gif=animation
        )
        for name, caption in FIGURES.items():
            if name in written:
                parts.append(_image(pathlib.Path(written[name]), caption, name))
    page = PAGE.format(title=html.escape(title), body="\n".join(parts))
    try:
        out.write_text(page, encoding="utf-8")
    except OSError as exc:
        raise OutputError(f"{out}: cannot be written ({exc.strerror})", path=out) from None
    return out
