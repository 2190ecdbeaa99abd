"""The ``bearingrs`` command."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _demo(args: argparse.Namespace) -> int:
    from . import scenarios

    sc = scenarios.seed_example()
    f = sc.formation
    lam_b = f.lambda_min_bearing_ff()
    lam_l = f.lambda_min_laplacian_ff()
    ric = sc.leader.riccati_report()
    mu = sc.controller.observer_gain
    out = sys.stdout
    out.write("bearingrs demo: the seed paper's example (data as printed)\n")
    out.write(
        f"  agents {f.n} (leaders {f.leaders}, followers {f.followers}), "
        f"edges {len(f.edges)}, dimension {f.dim}\n"
    )
    out.write(f"  lambda_min(B_ff) = {lam_b:.4f}   (the paper prints 0.1457)\n")
    out.write(
        f"  lambda_min(L_ff) = {lam_l:.4f};  2 lambda_min(L_ff) mu = {2 * lam_l * mu:.3f} "
        f"({'>' if 2 * lam_l * mu > 1 else '<='} 1)\n"
    )
    out.write(
        f"  Riccati residual {ric['residual']:.2e}, spectral abscissa of S^T - F^T F P "
        f"{ric['closed_loop_abscissa']:.4f}\n"
    )
    target = f.target(sc.initial.leader_positions)
    diff = target[:, None, :] - target[None, :, :]
    dist = np.linalg.norm(diff, axis=-1)[np.triu_indices(f.n, 1)]
    pair = np.triu_indices(f.n, 1)
    k = int(np.argmin(dist))
    out.write(
        f"  least target distance {dist[k]:.3e} (agents {pair[0][k]} and {pair[1][k]}; "
        "the paper prints 100)\n"
    )
    start = time.perf_counter()
    res = sc.simulate(
        args.t_final,
        args.dt,
        max(1, round(0.05 / args.dt)),
        progress=None if not args.quiet else False,
    )
    wall = time.perf_counter() - start
    steps = int(np.ceil(args.t_final / args.dt - 1e-9))
    s = res.summary()
    out.write(
        f"  simulated {args.t_final:g} s with dt = {args.dt:g} ({steps} RK4 steps) in "
        f"{wall:.3f} s\n"
    )
    out.write(
        f"  position error: max {s['max_position_error']:.3f} -> final "
        f"{s['final_max_position_error']:.3e}\n"
    )
    out.write(f"  least inter-agent distance over the run {s['min_distance']:.3e}\n")
    rise = float(np.max(np.diff(res.V1))) if len(res.V1) > 1 else 0.0
    note = (
        "it rose: the printed model breaks Property 2.3, so nothing forbids it"
        if rise > 0
        else "it never rose, although the printed model breaks Property 2.3"
    )
    out.write(f"  V1 {s['V1_initial']:.3f} -> {s['V1_final']:.3f} ({note})\n")
    out.write(f"  V2 {s['V2_initial']:.3f} -> {s['V2_final']:.3e}\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bearingrs`` console script."""
    parser = argparse.ArgumentParser(
        prog="bearingrs",
        description="Collision-free bearing-driven formation tracking for Euler-Lagrange agents.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo",
        help="simulate the seed paper's example and report on it",
        description="Simulates the seed paper's example (its data as printed, "
        "the values it omits chosen as documented in "
        "bearingrs.scenarios.seed_example) and prints what it found.",
    )
    demo.add_argument("--t-final", type=float, default=60.0, help="final time in s (default 60)")
    demo.add_argument("--dt", type=float, default=1e-3, help="RK4 step in s (default 1e-3)")
    demo.add_argument("--quiet", action="store_true", help="no progress bar")
    demo.set_defaults(func=_demo)
    args = parser.parse_args(argv)
    from .errors import BearingError

    try:
        return int(args.func(args))
    except BearingError as exc:
        sys.stderr.write(f"bearingrs: {type(exc).__name__}: {exc}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
