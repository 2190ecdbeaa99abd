"""The scenario file reader under fuzzing: any document, however damaged, loads to a
scenario that saves back to itself, or is refused with a BearingError naming the file and
the key; no other exception ever escapes."""

from __future__ import annotations

import copy

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bearingrs as br
from bearingrs import scenario_file

BASE = scenario_file.to_document(
    br.scenarios.seed_example_certified().replace(settings=br.Settings(1.0, 1e-3, 10, 2.0))
)

# TOML's values, nested a little: what a hand-edited file can hold
scalars = st.one_of(
    st.booleans(),
    st.integers(-(2**64), 2**64),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=12,
)


def _paths(doc, prefix=()):
    """Every key path of the document, down into lists."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


PATHS = list(_paths(BASE))


@st.composite
def damaged(draw):
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        node = doc
        try:
            for key in path[:-1]:
                node = node[key]
            action = draw(st.sampled_from(["replace", "delete", "add"]))
            if action == "replace":
                node[path[-1]] = draw(values)
            elif action == "delete":
                del node[path[-1]]
            elif isinstance(node, dict):
                node[draw(st.text(min_size=1, max_size=6))] = draw(values)
        except (KeyError, IndexError, TypeError):
            continue  # the path was removed by an earlier change
    return doc


@given(damaged())
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_a_damaged_document_loads_exactly_or_is_refused_by_name(doc):
    try:
        scenario, _ = scenario_file.from_document(doc, "fuzz.toml")
    except br.BearingError as exc:
        assert str(exc).startswith("fuzz.toml: "), str(exc)
        return
    # what loads is a scenario that writes itself back exactly
    again, _ = scenario_file.from_document(scenario_file.to_document(scenario), "again.toml")
    assert again == scenario
