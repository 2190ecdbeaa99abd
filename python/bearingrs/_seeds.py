"""The seeds of a campaign's runs and of an ensemble's drawn members: one rule for both, so
that member ``k`` of an ensemble drawn with master seed ``s`` is run ``k`` of a campaign
with master seed ``s``."""

from __future__ import annotations

import numpy as np


def run_seed(master: int, draw: int) -> int:
    """The seed of draw ``draw`` of a campaign with master seed ``master``:
    ``SeedSequence(master, spawn_key=(draw,))`` (what ``SeedSequence(master).spawn`` gives
    the ``draw``-th child) reduced to a non-negative 63-bit integer, so that it fits a TOML
    integer and a user can put it into a scenario file's ``[initial].seed``."""
    ss = np.random.SeedSequence(int(master), spawn_key=(int(draw),))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
