"""The plotting module: every figure draws something real, headless, without warnings."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors
import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

import bearingrs as br
from bearingrs import plotting
from bearingrs.plotting import _style

FIGURES = (
    "graph",
    "formation_profile",
    "observer_states",
    "position_errors",
    "min_distance",
    "lyapunov",
)


@pytest.fixture(autouse=True)
def close_figures():
    """Figures are made through pyplot: close them after each test (and leave the setting
    as the test found it)."""
    enabled = _style._USE_PYPLOT
    yield
    plt.close("all")
    _style._USE_PYPLOT = enabled


@pytest.fixture(scope="module")
def seed_run():
    sc = br.scenarios.seed_example()
    return sc, sc.simulate(3.0, 1e-3, 50, progress=False)


@pytest.fixture(scope="module")
def lattice_run():
    sc = br.scenarios.lattice_3d()
    return sc, sc.simulate(2.0, 1e-3, 50, progress=False)


@pytest.fixture(params=["seed", "lattice"])
def run(request, seed_run, lattice_run):
    return seed_run if request.param == "seed" else lattice_run


def near_target_lattice() -> br.Scenario:
    """The 3-D lattice started close to its target with small observer and sliding errors
    and exact parameters: every premise holds and so does the certificate."""
    sc = br.scenarios.lattice_3d()
    f = sc.formation
    rng = np.random.default_rng(7)
    nf, d, w = f.n_followers, f.dim, sc.leader.w
    target = f.target(sc.initial.leader_positions)
    initial = br.Initial(
        sc.initial.leader_positions,
        target[f.followers] + rng.uniform(-0.01, 0.01, (nf, d)),
        s=rng.uniform(-0.002, 0.002, (nf, d)),
        eta_tilde=rng.uniform(-0.002, 0.002, (nf, w)),
        theta_tilde=[np.zeros(m.n_params) for m in sc.model_list()],
    )
    return br.Scenario(f, sc.leader, sc.models, sc.controller, initial)


def assert_real_png(fig: Figure, path) -> None:
    assert isinstance(fig, Figure)
    fig.savefig(path, dpi=100)
    assert path.stat().st_size > 10_000
    pixels = matplotlib.image.imread(path)
    assert pixels.ndim == 3 and pixels.std() > 0


def line_by_gid(fig: Figure, gid: str):
    lines = [ln for ax in fig.axes for ln in ax.lines if ln.get_gid() == gid]
    assert len(lines) == 1, f"expected one line with gid {gid!r}, found {len(lines)}"
    return lines[0]


def test_plot_graph_draws_the_graph(run, tmp_path):
    sc, res = run
    assert_real_png(plotting.plot_graph(sc.formation), tmp_path / "spring.png")
    # leader positions only: the agents are drawn at the target (3-D axes for the lattice)
    leaders_only = plotting.plot_graph(sc.formation, sc.initial.leader_positions)
    assert (leaders_only.axes[0].name == "3d") == (sc.formation.dim == 3)
    assert_real_png(leaders_only, tmp_path / "leaders.png")
    assert plotting.plot_graph(res, "circular").axes[0].collections


def test_plot_graph_colours_leaders_red_and_followers_blue(seed_run):
    sc, _ = seed_run
    fig = plotting.plot_graph(sc.formation)
    (nodes,) = fig.axes[0].collections[1:]
    colours = nodes.get_facecolors()[:, :3]
    red = matplotlib.colors.to_rgb(plotting.LEADER_COLOR)
    blue = matplotlib.colors.to_rgb(plotting.FOLLOWER_COLOR)
    for i in range(sc.formation.n):
        expected = red if i in sc.formation.leaders else blue
        assert np.allclose(colours[i], expected)
    labels = sorted(t.get_text() for t in fig.axes[0].texts)
    assert labels == sorted(str(i) for i in range(sc.formation.n))


def test_plot_graph_draws_into_a_given_axes(seed_run, tmp_path):
    sc, _ = seed_run
    fig = Figure(figsize=(8, 4), layout="constrained")
    left, right = fig.subplots(1, 2)
    assert plotting.plot_graph(sc.formation, ax=right) is fig
    assert len(right.collections) == 2 and not left.collections


def test_plot_formation_profile(run, tmp_path):
    _, res = run
    fig = plotting.plot_formation_profile(res, snapshots=4)
    assert (fig.axes[0].name == "3d") == (res.q.shape[2] == 3)
    assert_real_png(fig, tmp_path / "profile.png")


def test_plot_observer_states_has_one_panel_per_component(run, tmp_path):
    _, res = run
    fig = plotting.plot_observer_states(res)
    w, nf = res.eta.shape[1], res.eta_hat.shape[1]
    assert len(fig.axes) == w
    for ax in fig.axes:
        assert len(ax.lines) == nf + 1
    assert_real_png(fig, tmp_path / "observer.png")


def test_plot_position_errors(run, tmp_path):
    _, res = run
    fig = plotting.plot_position_errors(res)
    assert len(fig.axes[0].lines) == res.position_error.shape[1]
    assert_real_png(fig, tmp_path / "errors.png")


def test_plot_min_distance(run, tmp_path):
    sc, res = run
    cert = sc.certificate(0.05)
    fig = plotting.plot_min_distance(res, safety_distance=0.05, certificate=cert)
    assert line_by_gid(fig, "safety_distance").get_ydata()[0] == pytest.approx(0.05)
    assert_real_png(fig, tmp_path / "min_distance.png")
    plain = plotting.plot_min_distance(res)
    assert [ln.get_gid() for ln in plain.axes[0].lines] == ["min_distance"]


def test_plot_lyapunov(run, tmp_path):
    _, res = run
    fig = plotting.plot_lyapunov(res)
    assert [ax.get_yscale() for ax in fig.axes] == ["log", "log"]
    assert_real_png(fig, tmp_path / "lyapunov.png")


def test_animate_writes_a_gif_with_several_frames(run, tmp_path):
    _, res = run
    path = plotting.animate(res, tmp_path / "formation.gif", max_frames=6, dpi=50)
    assert path == tmp_path / "formation.gif"
    assert path.read_bytes()[:4] == b"GIF8"
    with Image.open(path) as gif:
        assert 1 < gif.n_frames <= 6


def test_save_figures_writes_every_file_and_leaks_no_figures(seed_run, tmp_path):
    import matplotlib.pyplot as plt

    sc, res = seed_run
    cert = sc.certificate(2.0)
    before = plt.get_fignums()
    paths = plotting.save_figures(
        res, tmp_path / "out", safety_distance=2.0, certificate=cert, max_frames=4
    )
    assert plt.get_fignums() == before
    assert set(paths) == {*FIGURES, "formation"}
    for name in FIGURES:
        assert paths[name] == tmp_path / "out" / f"{name}.png"
        assert paths[name].stat().st_size > 10_000
    assert paths["formation"] == tmp_path / "out" / "formation.gif"
    assert paths["formation"].read_bytes()[:4] == b"GIF8"


def test_certified_bound_lies_below_the_simulated_distance_when_valid(lattice_run):
    sc, res = lattice_run
    cert = sc.certificate(0.05)
    assert cert.valid
    fig = plotting.plot_min_distance(res, certificate=cert)
    bound = line_by_gid(fig, "certified_bound").get_ydata()
    assert np.all(bound <= res.min_distance + 1e-12)
    # the lattice's default start is far from its target: the bound is below the axis
    assert np.all(bound <= 0)
    assert "below 0" in line_by_gid(fig, "certified_bound").get_label()


def test_certified_bound_when_the_certificate_holds():
    sc = near_target_lattice()
    gamma = 0.1
    cert = sc.certificate(gamma)
    assert cert.valid and cert.paper_holds and cert.sharp_holds
    res = sc.simulate(4.0, 1e-3, 20, progress=False)
    fig = plotting.plot_min_distance(res, safety_distance=gamma, certificate=cert)
    bound = line_by_gid(fig, "certified_bound").get_ydata()
    expected = cert.target_min_distance - math.sqrt(2) * cert.envelope_at(res.t)
    assert np.allclose(bound, expected)
    assert np.all(bound >= gamma)
    assert np.all(bound <= res.min_distance + 1e-12)
    paper = line_by_gid(fig, "paper_bound").get_ydata()
    assert paper[0] == pytest.approx(cert.target_min_distance - math.sqrt(cert.n) * cert.envelope)
    assert np.all(paper[0] <= bound + 1e-12)
    legend = fig.axes[0].get_legend()
    assert "not a guarantee" not in legend.get_title().get_text()


def test_invalid_certificate_is_flagged_in_the_legend(seed_run):
    sc, res = seed_run
    cert = sc.certificate(2.0)
    assert not cert.valid
    fig = plotting.plot_min_distance(res, certificate=cert)
    title = fig.axes[0].get_legend().get_title().get_text()
    assert "premises fail: not a guarantee" in title


def test_log_axes_survive_zeros_and_nan(seed_run, tmp_path):
    _, res = seed_run
    fake = br.Result(
        {
            **{name: getattr(res, name) for name in br.Result._ARRAYS},
            "theta_hat": res.theta_hat,
        },
        res.scenario,
    )
    fake.position_error = res.position_error.copy()
    fake.position_error[5:] = 0.0
    fake.V1 = res.V1.copy()
    fake.V1[3] = 0.0
    fake.V2 = np.full_like(res.V2, np.nan)
    errors = plotting.plot_position_errors(fake, log=True)
    assert errors.axes[0].get_yscale() == "log"
    assert_real_png(errors, tmp_path / "errors.png")
    fake.position_error = np.zeros_like(res.position_error)
    flat = plotting.plot_position_errors(fake)
    assert flat.axes[0].get_yscale() == "linear"
    flat.draw_without_rendering()
    lyapunov = plotting.plot_lyapunov(fake)
    assert "not available" in lyapunov.axes[1].texts[0].get_text()
    assert_real_png(lyapunov, tmp_path / "lyapunov.png")


def test_a_result_without_scenario_still_plots(seed_run, tmp_path):
    _, res = seed_run
    bare = br.Result(
        {**{name: getattr(res, name) for name in br.Result._ARRAYS}, "theta_hat": res.theta_hat}
    )
    assert_real_png(plotting.plot_formation_profile(bare), tmp_path / "profile.png")
    with pytest.raises(ValueError, match="Formation"):
        plotting.plot_graph(bare)
    fig = plotting.plot_observer_states(bare)
    assert "$\\hat\\eta_{2,k}$" in [ln.get_label() for ln in fig.axes[0].lines]


def test_importing_the_module_does_not_choose_a_backend():
    import subprocess
    import sys

    code = (
        "import sys, matplotlib; "
        "before = dict.__getitem__(matplotlib.rcParams, 'backend'); "
        "import bearingrs.plotting; "
        "after = dict.__getitem__(matplotlib.rcParams, 'backend'); "
        "sys.exit(int('matplotlib.pyplot' in sys.modules or before != after))"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_every_function_draws_into_given_axes(lattice_run):
    sc, res = lattice_run
    fig = Figure(figsize=(16, 10), layout="constrained")
    grid = fig.add_gridspec(3, 4)
    profile_ax = fig.add_subplot(grid[0, :2])
    errors_ax = fig.add_subplot(grid[0, 2:])
    distance_ax = fig.add_subplot(grid[1, :2])
    lyapunov_ax = fig.add_subplot(grid[1, 2:])
    observer_axes = [fig.add_subplot(grid[2, k]) for k in range(4)]
    assert plotting.plot_formation_profile(res, ax=profile_ax) is fig
    assert "projected on x-y" in profile_ax.get_title()
    assert plotting.plot_position_errors(res, ax=errors_ax) is fig
    cert = sc.certificate(0.05)
    assert plotting.plot_min_distance(res, certificate=cert, ax=distance_ax) is fig
    assert plotting.plot_lyapunov(res, ax=lyapunov_ax) is fig
    assert len(lyapunov_ax.lines) == 2 and lyapunov_ax.get_yscale() == "log"
    assert plotting.plot_observer_states(res, ax=observer_axes) is fig
    with pytest.raises(ValueError, match="components"):
        plotting.plot_observer_states(res, ax=observer_axes[:2])
    with pytest.raises(ValueError, match="components"):
        plotting.plot_observer_states(res, ax=observer_axes[0])
    assert len(fig.axes) == 8
    fig.draw_without_rendering()  # lays out and draws everything: no warning may arise
