"""The paper's numbering, read from its LaTeX source, in the check, the certificate and every
text of the repository; Assumption 2 on the target and on a trajectory; docs cite only files
that exist."""

from __future__ import annotations

import pathlib
import re

import numpy as np
import pytest

import bearingrs as br

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEED = ROOT / "docs" / "paper" / "cheng-guay-wang-che.tex"


def environments(kind: str) -> list[tuple[str, str]]:
    """``(label, body)`` of every ``\\begin{kind} ... \\end{kind}`` in the seed, in order:
    LaTeX numbers them 1, 2, ... in this order."""
    text = SEED.read_text()
    out = []
    pattern = r"\\begin\{" + kind + r"\}(.*?)\\end\{" + kind + r"\}"
    for m in re.finditer(pattern, text, re.S):
        body = m.group(1)
        label = re.search(r"\\label\{([^}]*)\}", body)
        out.append((label.group(1) if label else "", body))
    return out


# what each numbered statement of the paper says (a phrase of its LaTeX) and the words our
# items and premises under that number must carry
ASSUMPTIONS = {
    1: ("uq_amp", r"\mathcal{B}_{ff} \) is nonsingular", "B_ff nonsingular"),
    2: ("col_amp", "No collisions occur", "no collisions"),
    3: ("dec_amp", "is detectable", "detectable"),
    4: ("ld_amp", "no eigenvalues with positive real parts", "leader boundedness"),
    5: ("para_amp", "uniformly bounded", "bounded"),
}
LEMMAS = {
    1: ("lem1", "at least one leader that has a directed path"),
    2: ("lem2", "all eigenvalues of $L_{ff}$ have positive real parts"),
    3: ("dis_ob", r"2\lambda_{\min}(\mathcal{L}_{ff})\gamma > 1"),
    4: ("peb_lem", "Hurwitz"),
}
COUNTS = {"Assumption": 5, "Lemma": 4, "Remark": 6, "Theorem": 1, "Proposition": 1}


def test_the_seed_has_the_numbered_statements_we_cite():
    for kind, count in COUNTS.items():
        assert len(environments(kind)) == count, kind
    for k, (label, phrase, _) in ASSUMPTIONS.items():
        got_label, body = environments("Assumption")[k - 1]
        assert got_label == label and phrase in body, (k, got_label)
    for k, (label, phrase) in LEMMAS.items():
        got_label, body = environments("Lemma")[k - 1]
        assert got_label == label and phrase in body, (k, got_label)
    # Theorem 1 carries the gain condition of Lemma 3; Proposition 1 assumes 1, 3, 4 and 5
    (_, theorem), (_, prop) = environments("Theorem")[0], environments("Proposition")[0]
    assert r"2\lambda_{\min}(\mathcal{L}_{ff})\gamma > 1" in theorem
    cited = re.findall(r"\\ref\{([^}]*)\}", prop.split("if the initial")[0])
    assert cited == ["uq_amp", "dec_amp", "ld_amp", "para_amp"]
    # Remark 1 is the one on B p* = 0; Remark 3 the one on m_i (cited in the models)
    remarks = environments("Remark")
    assert remarks[0][0] == "uq_Rem" and r"\mathcal{B}p^{*}(t)" in remarks[0][1]
    assert remarks[2][0] == "EL_pro" and r"\underline{m}_i" in remarks[2][1]
    # Properties 2.1 to 2.3, as italic paragraphs
    props = re.findall(r"\\textit\{Property (2\.\d):\}", SEED.read_text())
    assert props == ["2.1", "2.2", "2.3"]


def test_the_check_numbers_the_assumptions_as_the_paper():
    report = br.scenarios.seed_example().check(samples=20)
    for k, (_, _, words) in ASSUMPTIONS.items():
        items = report[f"Assumption {k}"]
        assert items, f"Assumption {k} is not reported"
        assert all(words in i.condition for i in items), (k, [i.condition for i in items])
    (gain,) = report["Lemma 3, Theorem 1"]
    assert "2 lambda_min(L_ff) observer_gain > 1" in gain.condition
    (a5,) = report["Assumption 5"]
    assert np.isnan(a5.value) and "structural" in a5.condition
    named = {i.name for i in report.items}
    assert not any(re.fullmatch(r"Assumption [06-9]", n) for n in named)


def test_the_certificate_lists_the_premises_of_proposition_1():
    cert = br.scenarios.seed_example().certificate(0.1)
    names = [name for name, _, _ in cert.premises]
    numbered = [int(m.group(1)) for n in names if (m := re.match(r"Assumption (\d)", n))]
    # Proposition 1 assumes 1, 3, 4 and 5: Assumption 2 is what it proves
    assert numbered == [1, 3, 4, 5]
    for k in numbered:
        (name,) = [n for n in names if n.startswith(f"Assumption {k} ")]
        assert ASSUMPTIONS[k][2] in name, name
    assert any(n.startswith("Lemma 3 and Theorem 1") for n in names)


# A number for a statement of the paper: "Assumption 3", "Lemmas 1 and 2", "Remark 6" ...
# (not "Lemma 5.1" of a cited work nor "Theorem 10.3" of Higham's book).
CITE = re.compile(r"\b(Assumption|Lemma|Remark|Theorem|Proposition)s? (\d+)(?![.\d])")
FOREIGN = ("Kucera", "Higham", "ren2010", "Lemma 5.1")


def test_every_text_cites_statements_the_paper_has():
    files = [ROOT / "README.md"]
    for folder, pattern in (("docs", "*.md"), ("python", "*.py"), ("crates", "*.rs")):
        files += sorted((ROOT / folder).rglob(pattern))
    assert len(files) > 20
    wrong = []
    for path in files:
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if any(f in line for f in FOREIGN):
                continue
            for m in CITE.finditer(line):
                if int(m.group(2)) > COUNTS[m.group(1)] or int(m.group(2)) == 0:
                    wrong.append(f"{path.relative_to(ROOT)}:{number}: {m.group(0)}")
    assert not wrong, wrong


# a citation of a kind of statement next to a phrase saying what it is about (within 20
# characters before the phrase or 40 after) must carry the paper's number for it
CONTENT = [
    ("m_i", "Remark", 3),
    ("B p*", "Remark", 1),
    ("F(t)", "Lemma", 4),
    ("(S, F) detectable", "Assumption", 3),
    ("no collisions", "Assumption", 2),
    ("no eigenvalue of S", "Assumption", 4),
]


def test_texts_cite_each_statement_by_its_number():
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for folder, pattern in (("python", "*.py"), ("crates", "*.rs")):
        files += sorted((ROOT / folder).rglob(pattern))
    wrong = []
    for path in files:
        for number, line in enumerate(path.read_text().splitlines(), 1):
            for phrase, kind, expected in CONTENT:
                at = line.find(phrase)
                if at < 0:
                    continue
                for m in CITE.finditer(line):
                    near = at - 20 <= m.end() <= at or at + len(phrase) <= m.start() <= at + 40
                    if near and m.group(1) == kind and int(m.group(2)) != expected:
                        wrong.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not wrong, wrong


def test_docs_cite_only_files_that_exist():
    cited = re.compile(
        r"`((?:tests|docs|crates|python|scenarios|benches|scripts|seed|examples)/[^`:\s]+)"
    )
    missing = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for m in cited.finditer(path.read_text()):
            target = m.group(1).rstrip(".,;)")
            if not (ROOT / target).exists():
                missing.append(f"{path.name}: {target}")
    assert not missing, missing


def test_assumption_2_on_a_trajectory_is_the_least_sampled_distance():
    sc = br.scenarios.seed_example()
    res = br.simulate(sc, 0.2, 0.002, sample_every=5)
    least = min(
        np.linalg.norm(q[:, None] - q[None], axis=-1)[np.triu_indices(len(q), 1)].min()
        for q in res.q
    )
    item = res.assumption_2()
    assert item.name == "Assumption 2" and item.value == pytest.approx(least, rel=1e-12)
    assert item.passed == (least > 0) and item.relation == ">"
    above = res.assumption_2(safety_distance=least * 1.001)
    below = res.assumption_2(safety_distance=least * 0.999)
    assert not above.passed and below.passed and below.relation == ">="
    with pytest.raises(br.InvalidInput, match="safety_distance"):
        res.assumption_2(safety_distance=-1.0)
