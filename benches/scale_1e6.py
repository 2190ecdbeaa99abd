"""Build, analyse and run the 10^6-agent benchmark lattice from Python, timing each step
and sampling the resident memory (run it under ``/usr/bin/time -v`` for the peak).

Usage: ``python benches/scale_1e6.py [SIDE] [build|spectra|certificate|check|simulate]``
(default 1000, i.e. 10^6 agents, ``simulate``: four RK4 steps sampling only the end;
``spectra``: ``lambda_min(B_ff)`` and the proven bound on ``lambda_min(L_ff)``, timed). The
lattice has a leader per block of ``br.scenarios.BENCH_LEADER_SPACING`` agents a side.
"""

from __future__ import annotations

import sys
import threading
import time

import bearingrs as br


def rss_gb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1e6
    return float("nan")


class Sampler(threading.Thread):
    """Largest RSS seen since the last ``reset``, sampled every 20 ms."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.peak = 0.0
        self.trace: list[tuple[float, float]] = []
        self.start_time = time.perf_counter()

    def run(self) -> None:
        while True:
            r = rss_gb()
            self.peak = max(self.peak, r)
            self.trace.append((time.perf_counter() - self.start_time, r))
            time.sleep(0.02)

    def reset(self) -> None:
        self.peak = rss_gb()


def timed(label: str, sampler: Sampler, fn):
    sampler.reset()
    t = time.perf_counter()
    out = fn()
    print(f"{label}: {time.perf_counter() - t:.2f} s, peak RSS {sampler.peak:.2f} GB", flush=True)
    return out


def main() -> None:
    side = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    what = sys.argv[2] if len(sys.argv) > 2 else "simulate"
    sampler = Sampler()
    sampler.start()
    k = br.scenarios.BENCH_LEADER_SPACING
    sc = timed(
        f"planar_lattice({side}, {side}, leader_spacing={k})",
        sampler,
        lambda: br.scenarios.planar_lattice(side, side, leader_spacing=k),
    )
    if what == "build":
        timed(
            f"formations.lattice_scenario({side}, leader_spacing={k})",
            sampler,
            lambda: br.formations.lattice_scenario(side, leader_spacing=k),
        )
    elif what == "spectra":
        f = sc.formation
        lam = timed("lambda_min(B_ff)", sampler, f.lambda_min_bearing_ff)
        bound = timed("cell bound on lambda_min(L_ff)", sampler, f.laplacian_ff_cell_bound)
        print(f"  lambda_min(B_ff) = {lam:.6e}; lambda_min(L_ff) >= {bound:.6e}")
    elif what == "certificate":
        print(timed("certificate(0.1)", sampler, lambda: sc.certificate(0.1)))
    elif what == "check":
        print(timed("check(samples=200)", sampler, lambda: sc.check(samples=200)))
    elif what == "simulate":
        # the progress callback sees the time loop (after the set-up's target solve)
        in_loop: list[float] = []
        before = rss_gb()
        res = timed(
            "simulate(4 RK4 steps, samples at t = 0 and the end)",
            sampler,
            lambda: sc.simulate(
                4e-5, 1e-5, sample_every=4, progress=lambda s, t: in_loop.append(rss_gb())
            ),
        )
        print(
            f"  RSS: before {before:.2f} GB, in the time loop {max(in_loop):.2f} GB, "
            f"with the result {rss_gb():.2f} GB; samples {len(res.t)}"
        )


if __name__ == "__main__":
    main()
