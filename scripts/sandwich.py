"""The sandwich of docs/conservativeness.md: certified <= true worst <= found least distance
over a family of initial sets, for the certified seed example and a 5 x 4 lattice.

    python scripts/sandwich.py [--budget N] [--out DIR]

writes DIR/sandwich.csv, DIR/sandwich.md (the tables of the page) and DIR/sandwich.png (its
figure, copied to docs/figures/sandwich.png; default DIR: sandwich). The tests import
:func:`seed_family` and :func:`lattice_family` so that they check the ordering on the very
sets of the figure.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np

import bearingrs as br

ROOT = pathlib.Path(__file__).resolve().parent.parent

#: The offset radii of the family: followers anywhere in ``target + [-r, r]^d``.
RADII = (0.5, 1.0, 2.0, 5.0, 10.0)

#: The runs' horizon: every least distance of these runs is reached in the first seconds.
T_FINAL = 10.0


def seed_family() -> tuple[br.Scenario, dict[float, dict]]:
    """The certified seed example and its offset boxes of radius :data:`RADII`."""
    sc = br.Scenario.load(ROOT / "scenarios" / "seed_example_certified.toml")
    family = {r: {"initial.follower_positions": br.sets.Box(-r, r, around="target")} for r in RADII}
    return sc, family


def lattice_family() -> tuple[br.Scenario, dict[float, dict]]:
    """A 5 x 4 lattice of spacing 10 (point masses, leaders chosen by
    :func:`bearingrs.design.select_leaders`), from its target, and offset boxes of radius
    ``RADII / 5``."""
    f, positions = br.formations.lattice_2d(5, 4, spacing=10.0)
    choice = br.design.select_leaders(positions, f.edges, 2)
    formation = br.Formation.from_positions(positions, f.edges, list(choice.leaders))
    leader = br.LeaderSystem(*(np.asarray(x) for x in _seed_leader()))
    mu = br.design.gains(_bare(formation, leader, positions), 2.0, margin=0.5).observer_gain
    sc = _bare(formation, leader, positions, mu)
    family = {
        r / 5: {"initial.follower_positions": br.sets.Box(-r / 5, r / 5, around="target")}
        for r in RADII
    }
    return sc, family


def _seed_leader():
    seed = br.scenarios.seed_example().leader
    return seed.S, seed.F, seed.eta0


def _bare(formation, leader, positions, mu: float = 1.0) -> br.Scenario:
    initial = br.Initial(
        positions[formation.leaders],
        positions[formation.followers],
        theta_tilde=[np.zeros(2)] * formation.n_followers,
    )
    return br.Scenario(
        formation,
        leader,
        br.models.PointMass(2, 1.0, 0.5),
        br.Controller(mu, 2.0, 1.0),
        initial,
        settings=br.Settings(T_FINAL, 1e-3, 50, safety_distance=2.0),
    )


def _markdown(frame) -> str:
    cols = ["member", "paper_bound", "sharp_bound", "falsified", "sampled", "gap"]
    lines = [
        "| r | certified (paper) | certified (sharper) | found (CMA-ES) | found (random) | gap |",
        "|---|---|---|---|---|---|",
    ]
    for _, row in frame[cols].iterrows():
        lines.append("| " + " | ".join(f"{row[c]:.4g}" for c in cols) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=96, help="runs per search (96)")
    parser.add_argument("--out", default="sandwich", help="output folder (sandwich)")
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    frames, texts = [], []
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, (name, make) in zip(
        axes, (("seed example (certified)", seed_family), ("lattice 5 x 4", lattice_family))
    ):
        sc, family = make()
        start = time.perf_counter()
        frame = br.conservativeness(sc, family, budget=args.budget, seed=0, t_final=T_FINAL)
        wall = time.perf_counter() - start
        frame.insert(0, "formation", name)
        frames.append(frame)
        texts.append(f"{name} ({wall:.0f} s)\n\n{_markdown(frame)}")
        r = frame["member"].to_numpy(dtype=float)
        ax.plot(r, frame["sampled"], "s-", color="0.6", label="found, random sampling")
        ax.plot(r, frame["falsified"], "o-", color="C3", label="found, CMA-ES")
        ax.plot(r, frame["sharp_bound"], "^-", color="C0", label="certified, sharper form")
        ax.plot(r, frame["paper_bound"], "v--", color="C0", label="certified, paper's form")
        ax.fill_between(r, frame["certified"], frame["falsified"], color="C1", alpha=0.2)
        ax.set_xscale("log")
        ax.set_xlabel("offset radius r (followers in target + [-r, r]^2)")
        ax.set_ylabel("least inter-agent distance")
        ax.set_title(name)
    axes[0].legend(loc="lower left", fontsize=8)
    fig.savefig(out / "sandwich.png", dpi=120)
    pd.concat(frames).to_csv(out / "sandwich.csv", index=False)
    (out / "sandwich.md").write_text("\n".join(texts))
    print("\n".join(texts))


if __name__ == "__main__":
    main()
