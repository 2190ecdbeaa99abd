"""Scenario files (TOML): everything a run needs, read with the standard library's
``tomllib`` and written by a small emitter, so that ``load(save(s))`` reproduces ``s``
exactly.

Layout::

    [formation]   n, leaders, edges, and bearings (m x d) or positions (n x d, nominal)
    [leader]      S, F, eta0
    [[models]]    kind, theta, optional dim (point_mass) and followers (default: all)
    [controller]  observer_gain, k_s, k_theta (scalar, diagonal, matrix, or one per follower)
    [initial]     leader_positions, follower_positions, and at most one of
                  follower_velocities / s, eta_hat / eta_tilde, theta_hat / theta_tilde;
                  any of them except leader_positions may be a distribution table
                  {distribution = "uniform", low, high} or {distribution = "normal", mean, std}
                  (follower_positions also takes around = "target" or "origin"), drawn from
                  ``seed``
    [simulation]  t_final, dt, sample_every
    [certificate] safety_distance
"""

from __future__ import annotations

import pathlib

from . import _scenario_reader
from ._scenario_reader import DEFAULT_SETTINGS, ScenarioFileError
from ._scenario_writer import dumps, save, to_document
from .scenario import Scenario

__all__ = [
    "DEFAULT_SETTINGS",
    "ScenarioFileError",
    "dumps",
    "from_document",
    "load",
    "save",
    "to_document",
]


def from_document(doc: dict, path: str = "<document>"):
    """Builds ``(Scenario, Settings)`` from a parsed scenario document.

    Every problem is a :class:`ScenarioFileError` naming the file and the section or key,
    a damaged document's too (a table where a list belongs, a string where a number
    does): never a raw ``TypeError``."""
    return _scenario_reader.from_document(doc, path, Scenario)


def load(path: str | pathlib.Path):
    """Reads a scenario file: ``(Scenario, Settings)``."""
    return _scenario_reader.load(path, Scenario)
