"""Readable reports: the assumption check and the Proposition 1 certificate."""

from __future__ import annotations

import html
import math
import textwrap
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core


def _fmt(x: Any) -> str:
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if math.isnan(x):
            return "-"
        if x == 0 or 1e-3 <= abs(x) < 1e5:
            return f"{x:.6g}"
        return f"{x:.3e}"
    return str(x)


def _same(a: Any, b: Any) -> bool:
    """Equality where NaN (a structural condition's value, a term not computed) equals NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return bool(a == b)


@dataclass(frozen=True, eq=False)
class CheckItem:
    """One condition: its number, the threshold it is compared with and the verdict."""

    name: str
    condition: str
    value: float
    relation: str
    threshold: float
    passed: bool
    detail: str = ""

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CheckItem):
            return NotImplemented
        return _same(vars(self), vars(other))

    def __hash__(self) -> int:
        return hash((self.name, self.condition, self.passed, self.detail))


@dataclass
class CheckReport:
    """Every assumption of the paper checked on one scenario. ``str(report)`` is a table;
    :meth:`to_dict` gives the same as plain data."""

    items: list[CheckItem] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """Whether every condition holds."""
        return all(i.passed for i in self.items)

    @property
    def failures(self) -> list[CheckItem]:
        """The conditions that fail."""
        return [i for i in self.items if not i.passed]

    def __getitem__(self, name: str) -> list[CheckItem]:
        return [i for i in self.items if i.name == name]

    def to_dict(self) -> dict[str, Any]:
        """The report as plain data."""
        return {"passed": self.passed, "items": [vars(i).copy() for i in self.items]}

    def __str__(self) -> str:
        """A table at most :data:`WIDTH` columns wide: one line per condition with its
        verdict, number, value and threshold, then what it checks and the detail, wrapped."""
        head = [
            (
                "ok" if i.passed else "FAIL",
                i.name,
                _fmt(i.value),
                (f"{i.relation} {_fmt(i.threshold)}" if not math.isnan(i.threshold) else ""),
            )
            for i in self.items
        ]
        widths = [max([len(r[k]) for r in head] + [0]) for k in range(3)]
        lines = []
        for item, row in zip(self.items, head):
            first = "  ".join(row[k].ljust(widths[k]) for k in range(3)) + "  " + row[3]
            lines.append(first.rstrip()[:WIDTH])
            for text in (item.condition, item.detail):
                if text:
                    lines.extend(
                        textwrap.wrap(
                            text, WIDTH, initial_indent=" " * 6, subsequent_indent=" " * 8
                        )
                    )
        verdict = (
            "every assumption holds" if self.passed else (f"{len(self.failures)} condition(s) fail")
        )
        return "\n".join([*lines, "", verdict])

    def to_frame(self) -> Any:
        """The report as a ``pandas.DataFrame`` (optional dependency pandas): one row per
        condition with ``name``, ``condition``, ``value``, ``relation``, ``threshold``,
        ``passed`` and ``detail``."""
        pd = _pandas("CheckReport.to_frame")
        return pd.DataFrame([vars(i) for i in self.items], columns=list(CHECK_COLUMNS))

    def _repr_html_(self) -> str:
        rows = []
        for i in self.items:
            colour = "#1a7f37" if i.passed else "#c62828"
            verdict = "ok" if i.passed else "FAIL"
            threshold = "" if math.isnan(i.threshold) else f"{i.relation} {_fmt(i.threshold)}"
            rows.append(
                f'<tr><td style="color:{colour};font-weight:bold">{verdict}</td>'
                + "".join(
                    f"<td>{html.escape(x)}</td>"
                    for x in (i.name, i.condition, _fmt(i.value), threshold, i.detail)
                )
                + "</tr>"
            )
        verdict = (
            "every assumption holds" if self.passed else f"{len(self.failures)} condition(s) fail"
        )
        return (
            '<table style="border-collapse:collapse;font-size:12px;text-align:left">'
            "<tr><th></th><th>item</th><th>condition</th><th>value</th><th>threshold</th>"
            "<th>detail</th></tr>" + "".join(rows) + f"</table><p>{html.escape(verdict)}</p>"
        )


#: Width of the text tables.
WIDTH = 100

#: Columns of :meth:`CheckReport.to_frame`.
CHECK_COLUMNS = ("name", "condition", "value", "relation", "threshold", "passed", "detail")


def _pandas(what: str) -> Any:
    try:
        import pandas as pd
    except ImportError:
        raise ImportError(
            f"{what} needs pandas, an optional dependency: pip install 'bearingrs[sweep]'"
        ) from None
    return pd


class Certificate:
    """Proposition 1 for one scenario: every term, the paper's condition and a sharper one.

    The paper's condition reads ``target_min_distance >= sqrt(n) (|q~_f(0)| + D_bar /
    lambda_min(B_ff)) + gamma``; the sharper ``target_min_distance >= sqrt(2)
    max(|q~_f(0)|, D_bar / lambda_min(B_ff)) + gamma`` (proof in docs/certificate.md).
    Either guarantees ``min_distance >= gamma`` only when every premise holds (``valid``).

    ``lambda_min(B_ff)`` and ``lambda_min(L_ff)`` come in two forms: the eigen-solver's
    ``*_estimate`` (a Rayleigh quotient, at or above the true value) and the ``*_bound`` a
    Cholesky factorisation of the shifted matrix proves (at or below it, rounding included);
    every term and verdict uses the bound (``lambda_min_bff`` and ``lambda_min_lff`` are the
    bounds). See docs/certificate.md, "Proven spectral bounds".
    """

    # every term, as the core computes it (see the class docstring)
    safety_distance: float
    n: int
    lambda_min_bff: float
    lambda_min_bff_estimate: float
    lambda_min_bff_bound: float
    lambda_min_lff: float
    lambda_min_lff_estimate: float
    lambda_min_lff_bound: float
    lambda_min_pf: float
    V1_0: float
    V2_0: float
    inertia_lower_bounds: list[float]
    min_inertia_lower_bound: float
    F_norm: float
    D_s: float
    D_v: float
    D_bar: float
    q_tilde0: float
    target_min_distance: float
    paper_rhs: float
    sharp_rhs: float
    envelope: float
    #: Whether every premise of Proposition 1 holds.
    valid: bool
    #: Whether the paper's condition holds (a guarantee only when ``valid``).
    paper_holds: bool
    #: Whether the sharper condition holds (a guarantee only when ``valid``).
    sharp_holds: bool
    observer_terms_bounded: bool
    #: ``(name, holds, detail)`` of every premise.
    premises: list[tuple[str, bool, str]]

    _TERMS = (
        "safety_distance",
        "n",
        "lambda_min_bff_estimate",
        "lambda_min_bff_bound",
        "lambda_min_lff_estimate",
        "lambda_min_lff_bound",
        "lambda_min_pf",
        "V1_0",
        "V2_0",
        "min_inertia_lower_bound",
        "F_norm",
        "D_s",
        "D_v",
        "D_bar",
        "q_tilde0",
        "target_min_distance",
        "paper_rhs",
        "sharp_rhs",
        "envelope",
    )

    def __init__(self, data: dict[str, Any]):
        self._data = data
        for k, v in data.items():
            setattr(self, k, v)
        self.inertia_lower_bounds = list(data["inertia_lower_bounds"])
        self.premises = [tuple(p) for p in data["premises"]]

    def __eq__(self, other: object) -> bool:
        """Equal when every term, premise and verdict is (NaN equal to NaN)."""
        if not isinstance(other, Certificate):
            return NotImplemented
        return _same(self._data, other._data)

    __hash__ = None  # type: ignore[assignment]

    @property
    def paper_margin(self) -> float:
        """``target_min_distance - paper_rhs``."""
        return self.target_min_distance - self.paper_rhs

    @property
    def sharp_margin(self) -> float:
        """``target_min_distance - sharp_rhs``."""
        return self.target_min_distance - self.sharp_rhs

    @property
    def holds(self) -> bool:
        """Whether the paper's condition holds (and its premises)."""
        return bool(self.paper_holds)

    def envelope_at(self, t: Any) -> np.ndarray:
        """The bound on ``|q~_f(t)|`` before the paper relaxes it:
        ``exp(-lambda t) |q~_f(0)| + (1 - exp(-lambda t)) D_bar / lambda``."""
        times = np.asarray(t, dtype=float)
        flat = np.ascontiguousarray(times.reshape(-1))
        envelope = _core.envelope_at(self.lambda_min_bff, self.q_tilde0, self.D_bar, flat)
        return envelope.reshape(times.shape)

    def to_dict(self) -> dict[str, Any]:
        """Every term as plain data."""
        out = dict(self._data)
        out["paper_margin"] = self.paper_margin
        out["sharp_margin"] = self.sharp_margin
        return out

    def __str__(self) -> str:
        names = {
            "safety_distance": "safety distance gamma",
            "n": "agents n",
            "lambda_min_bff_estimate": "lambda_min(B_ff), estimate",
            "lambda_min_bff_bound": "lambda_min(B_ff) >=, proven (used below)",
            "lambda_min_lff_estimate": "lambda_min(L_ff), estimate",
            "lambda_min_lff_bound": "lambda_min(L_ff) >=, proven (used below)",
            "lambda_min_pf": "lambda_min(P_f)",
            "V1_0": "V1(0)",
            "V2_0": "V2(0)",
            "min_inertia_lower_bound": "min_i inf_q lambda_min(M_i)",
            "F_norm": "|F|",
            "D_s": "D_s = sqrt(V1(0) / min m_i)",
            "D_v": "D_v = |F| sqrt(V2(0) / lambda_min(P_f))",
            "D_bar": "D_bar = D_s + D_v",
            "q_tilde0": "|q~_f(0)|",
            "target_min_distance": "least target distance",
            "envelope": "envelope |q~_f(0)| + D_bar / lambda_min(B_ff)",
            "paper_rhs": "paper: sqrt(n)(|q~_f(0)| + D_bar/lambda) + gamma",
            "sharp_rhs": "sharper: sqrt(2) max(|q~_f(0)|, D_bar/lambda) + gamma",
        }
        w = max(len(v) for v in names.values())
        lines = ["Proposition 1 (collision certificate)"]
        for k in self._TERMS:
            lines.append(f"  {names[k].ljust(w)}  {_fmt(getattr(self, k))}")
        lines.append("  premises:")
        for name, ok, detail in self.premises:
            lines.extend(
                textwrap.wrap(
                    f"[{'ok' if ok else 'FAIL'}] {name}: {detail}",
                    WIDTH,
                    initial_indent="    ",
                    subsequent_indent="        ",
                )
            )
        lines.append(
            f"  paper condition:   {'holds' if self.paper_holds else 'does not hold'} "
            f"(margin {_fmt(self.paper_margin)})"
        )
        lines.append(
            f"  sharper condition: {'holds' if self.sharp_holds else 'does not hold'} "
            f"(margin {_fmt(self.sharp_margin)})"
        )
        if getattr(self, "observer_terms_bounded", False):
            lines.append(
                "  large formation: lambda_min(P_f) is a lower bound and V2(0) an upper bound "
                "(docs/certificate.md, 'Large formations'), so both conditions are conservative"
            )
        if not self.valid:
            lines.append("  the premises fail, so neither condition is a guarantee here")
        return "\n".join(lines)

    def to_frame(self) -> Any:
        """Every term as a ``pandas.DataFrame`` (optional dependency pandas), one row per
        term (``term``, ``value``), then every premise (``term`` its name, ``value``
        whether it holds, ``detail``) and both verdicts with their margins."""
        pd = _pandas("Certificate.to_frame")
        rows = [
            {"kind": "term", "term": k, "value": getattr(self, k), "detail": ""}
            for k in self._TERMS
        ]
        rows += [
            {"kind": "premise", "term": name, "value": bool(ok), "detail": detail}
            for name, ok, detail in self.premises
        ]
        rows += [
            {
                "kind": "verdict",
                "term": "paper condition",
                "value": bool(self.paper_holds),
                "detail": f"margin {_fmt(self.paper_margin)}",
            },
            {
                "kind": "verdict",
                "term": "sharper condition",
                "value": bool(self.sharp_holds),
                "detail": f"margin {_fmt(self.sharp_margin)}",
            },
        ]
        return pd.DataFrame(rows, columns=["kind", "term", "value", "detail"])

    def _repr_html_(self) -> str:
        def verdict(ok: bool) -> str:
            colour = "#1a7f37" if ok else "#c62828"
            return (
                f'<span style="color:{colour};font-weight:bold">{"holds" if ok else "fails"}</span>'
            )

        terms = "".join(
            f"<tr><td>{html.escape(k)}</td><td>{html.escape(_fmt(getattr(self, k)))}</td></tr>"
            for k in self._TERMS
        )
        premises = "".join(
            f"<tr><td>{verdict(bool(ok))}</td><td>{html.escape(name)}</td>"
            f"<td>{html.escape(detail)}</td></tr>"
            for name, ok, detail in self.premises
        )
        table = '<table style="border-collapse:collapse;font-size:12px;text-align:left">'
        return (
            "<div><b>Proposition 1 (collision certificate)</b>"
            f"<p>paper condition {verdict(bool(self.paper_holds))} (margin "
            f"{html.escape(_fmt(self.paper_margin))}); sharper condition "
            f"{verdict(bool(self.sharp_holds))} (margin {html.escape(_fmt(self.sharp_margin))})"
            + ("" if self.valid else "; the premises fail, so neither is a guarantee")
            + f"</p>{table}{terms}</table><p>premises</p>{table}{premises}</table></div>"
        )

    def __repr__(self) -> str:
        return (
            f"Certificate(gamma={self.safety_distance}, paper_holds={self.paper_holds}, "
            f"sharp_holds={self.sharp_holds}, valid={self.valid})"
        )
