"""What a notebook shows for a scenario and a result: their numbers, as HTML."""

from __future__ import annotations

import base64
import html
import re

import numpy as np

import bearingrs as br


def _cells(page: str) -> list[str]:
    return [html.unescape(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", page)]


def test_a_scenario_shows_its_parts():
    import matplotlib.pyplot as plt

    sc = br.scenarios.seed_example_certified()
    before = plt.get_fignums()
    page = sc._repr_html_()
    cells = _cells(page)
    assert cells[cells.index("agents") + 1] == str(sc.formation.n)
    assert cells[cells.index("observer gain mu") + 1] == f"{sc.controller.observer_gain:.6g}"
    assert cells[cells.index("leaders (in order)") + 1] == ", ".join(map(str, sc.formation.leaders))
    assert page.count("<tr>") == len(cells) // 2
    # and the graph, as a PNG
    png = re.search(r'src="data:image/png;base64,([^"]+)"', page)
    assert png is not None and base64.b64decode(png.group(1))[:4] == b"\x89PNG"
    assert plt.get_fignums() == before  # drawn off pyplot: nothing left for plt.show()


def test_a_result_shows_its_summary_and_a_figure():
    sc = br.scenarios.seed_example_certified()
    res = sc.simulate(0.2, 1e-3, 20, progress=False)
    page = res._repr_html_()
    cells = _cells(page)
    want = res.summary()
    for key, value in want.items():
        shown = cells[cells.index(key.replace("_", " ")) + 1]
        assert shown == (str(value) if isinstance(value, int) else f"{value:.6g}"), key
    png = re.search(r'src="data:image/png;base64,([^"]+)"', page)
    assert png is not None
    data = base64.b64decode(png.group(1))
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = np.frombuffer(data[16:24], dtype=">u4")
    assert (width, height) == (360, 192)  # 4.5 x 2.4 inches at 80 dpi


def test_reports_and_certificates_as_tables_text_and_html():
    for sc in (br.scenarios.seed_example(), br.scenarios.seed_example_certified()):
        report, cert = sc.check(), sc.certificate(2.0)
        for text in (str(report), str(cert)):
            assert max(len(line) for line in text.splitlines()) <= 100
        frame = report.to_frame()
        assert len(frame) == len(report.items)
        assert list(frame["passed"]) == [i.passed for i in report.items]
        assert list(frame["name"]) == [i.name for i in report.items]
        page = report._repr_html_()
        assert page.count("FAIL") == len(report.failures)
        assert page.count("#c62828") == len(report.failures)
        terms = cert.to_frame()
        values = terms[terms["kind"] == "term"].set_index("term")["value"]
        assert values["D_bar"] == cert.D_bar and values["paper_rhs"] == cert.paper_rhs
        premises = terms[terms["kind"] == "premise"]
        assert list(premises["value"]) == [bool(p[1]) for p in cert.premises]
        html_page = cert._repr_html_()
        assert ("paper condition" in html_page) and (
            ("holds" if cert.paper_holds else "fails") in html_page
        )
