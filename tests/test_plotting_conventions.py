"""Plotting as matplotlib users expect it: ``br.plotting`` imported lazily, figures made
through pyplot unless asked otherwise, ``ax=`` and ``**kwargs`` reaching the artists, a
readable 3-D profile and Lyapunov functions that are zero drawn as zero."""

from __future__ import annotations

import math
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

import bearingrs as br
from bearingrs import plotting
from bearingrs.plotting import _drawing, _style


@pytest.fixture(autouse=True)
def close_figures():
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
    return sc, sc.simulate(6.0, 1e-3, 100, progress=False)


@pytest.fixture(scope="module")
def exact_observer_run(seed_run):
    """The seed's example with the observers started at the leader system's state: every
    ``eta_hat_i`` equals ``eta`` at every sample, so ``V2`` is identically zero."""
    sc, _ = seed_run
    ini = sc.initial
    sc = sc.replace(initial=br.Initial(ini.leader_positions, ini.follower_positions))
    return sc.simulate(3.0, 1e-3, 50, progress=False)


@pytest.fixture(scope="module")
def at_rest_run(seed_run):
    """The seed's example started on its target with exact parameters and observers:
    ``V1`` is zero but for the rounding of the target's solve."""
    sc, _ = seed_run
    f, ini = sc.formation, sc.initial
    target = f.target(ini.leader_positions)[f.followers]
    theta_tilde = [np.zeros(m.n_params) for m in sc.model_list()]
    sc = sc.replace(initial=br.Initial(ini.leader_positions, target, theta_tilde=theta_tilde))
    return sc.simulate(3.0, 1e-3, 50, progress=False)


def makers(sc, res):
    return {
        "graph": lambda: plotting.plot_graph(sc.formation),
        "formation_profile": lambda: plotting.plot_formation_profile(res),
        "observer_states": lambda: plotting.plot_observer_states(res),
        "position_errors": lambda: plotting.plot_position_errors(res),
        "min_distance": lambda: plotting.plot_min_distance(res),
        "lyapunov": lambda: plotting.plot_lyapunov(res),
    }


# --------------------------------------------------------------------------- import


def test_plotting_is_an_attribute_imported_on_first_use():
    code = (
        "import sys\n"
        "import bearingrs as br\n"
        "assert 'bearingrs.plotting' not in sys.modules, 'imported eagerly'\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported by import bearingrs'\n"
        "assert 'plotting' in br.__all__\n"
        "module = br.plotting\n"
        "assert module is sys.modules['bearingrs.plotting']\n"
        "assert callable(module.plot_lyapunov)\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported before a figure'\n"
        "try:\n"
        "    br.no_such_thing\n"
        "except AttributeError as exc:\n"
        "    assert 'no_such_thing' in str(exc)\n"
        "else:\n"
        "    raise SystemExit('no AttributeError')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


# --------------------------------------------------------------------------- pyplot


@pytest.mark.parametrize(
    "name",
    [
        "graph",
        "formation_profile",
        "observer_states",
        "position_errors",
        "min_distance",
        "lyapunov",
    ],
)
def test_figures_are_made_through_pyplot(seed_run, name):
    sc, res = seed_run
    before = set(plt.get_fignums())
    fig = makers(sc, res)[name]()
    assert set(plt.get_fignums()) == before | {fig.number}
    assert plt.gcf() is fig  # plt.show(), plt.savefig and inline backends see it


def test_use_pyplot_false_keeps_figures_off_pyplot(seed_run):
    sc, res = seed_run
    with plotting.use_pyplot(False):
        off = [make() for make in makers(sc, res).values()]
    assert plt.get_fignums() == []
    assert all(isinstance(fig, Figure) and fig.canvas.manager is None for fig in off)
    on = plotting.plot_position_errors(res)  # the block restored the setting
    assert plt.get_fignums() == [on.number]
    plotting.use_pyplot(False)  # called, it stays
    plotting.plot_lyapunov(res)
    plotting.plot_min_distance(res)
    assert plt.get_fignums() == [on.number]
    plotting.use_pyplot(True)
    again = plotting.plot_lyapunov(res)
    assert plt.get_fignums() == [on.number, again.number]
    with pytest.raises(br.InvalidInput, match="enabled: 'no'"):
        plotting.use_pyplot("no")


def test_save_figures_opens_nothing_in_pyplot_and_resets_the_setting(seed_run, tmp_path):
    sc, res = seed_run
    assert _style._USE_PYPLOT
    paths = plotting.save_figures(res, tmp_path, certificate=sc.certificate(2.0), gif=False)
    assert len(paths) == 6 and plt.get_fignums() == []
    fig = plotting.plot_lyapunov(res)
    assert plt.get_fignums() == [fig.number]


def test_the_commands_figures_leave_pyplot_empty(tmp_path):
    from bearingrs import cli

    sc = br.scenarios.seed_example()
    res = sc.simulate(1.0, 1e-3, 100, progress=False)
    res.save(tmp_path / "result.npz")
    code = cli.main(
        ["plot", str(tmp_path / "result.npz"), "--out", str(tmp_path), "--no-gif", "--quiet"]
    )
    assert code == 0
    assert (tmp_path / "lyapunov.png").stat().st_size > 10_000
    assert plt.get_fignums() == []


INLINE_SESSION = """
from IPython.core.interactiveshell import InteractiveShell

shell = InteractiveShell.instance()
shown = []
shell.display_pub.publish = lambda data, metadata=None, **kw: shown.append(sorted(data))
shell.enable_gui = lambda gui=None: None  # no event loop to hook: inline needs none
shell.run_line_magic("matplotlib", "inline")

def run(code):
    result = shell.run_cell(code)
    if not result.success:
        error = result.error_in_exec or result.error_before_exec
        raise SystemExit(f"cell failed: {code!r}: {error!r}")

run("import bearingrs as br")
run("res = br.scenarios.seed_example().simulate(1.0, 1e-3, 100, progress=False)")
shown.clear()
run("fig = br.plotting.plot_lyapunov(res)")
assert shown == [["image/png", "text/plain"]], shown  # the inline backend showed it
shown.clear()
run("with br.plotting.use_pyplot(False):\\n    fig = br.plotting.plot_lyapunov(res)")
assert shown == [], shown  # off pyplot: nothing shown
run("anim = res.animate(max_frames=3, dpi=30)")
data, _ = shell.display_formatter.format(shell.user_ns["anim"])
assert "<script" in data["text/html"], sorted(data)
assert shown == [], shown  # the animation's figure is not a pyplot figure
print("ok")
"""


def test_an_ipython_session_with_the_inline_backend_shows_the_figures():
    """What a notebook does: IPython's inline backend shows every pyplot figure made in a
    cell, none made off pyplot, and an animation displays as HTML with its script."""
    pytest.importorskip("IPython")
    pytest.importorskip("matplotlib_inline")
    done = subprocess.run(
        [sys.executable, "-c", INLINE_SESSION], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-2000:]


# --------------------------------------------------------------------------- kwargs


def test_plot_graph_forwards_kwargs_to_the_edges(seed_run):
    sc, _ = seed_run
    f = sc.formation
    target = f.target(sc.initial.leader_positions)
    fig = plotting.plot_graph(f, target, color="k", lw=3.5, linestyle="--", alpha=0.5)
    edges = fig.axes[0].collections[0]
    segments = np.array(edges.get_segments())
    expected = np.stack([target[[i for i, _ in f.edges]], target[[j for _, j in f.edges]]], 1)
    assert np.allclose(segments, expected)
    assert np.allclose(edges.get_linewidths(), 3.5)
    assert np.allclose(edges.get_edgecolor()[:, :3], 0.0) and edges.get_alpha() == 0.5
    assert edges.get_linestyle()[0][1] is not None  # dashed
    # the agents keep their roles' colours
    nodes = fig.axes[0].collections[1].get_facecolors()[:, :3]
    assert np.allclose(nodes[f.leaders[0]], mcolors.to_rgb(plotting.LEADER_COLOR))


@pytest.mark.parametrize("which", ["seed", "lattice"])
def test_plot_formation_profile_forwards_kwargs_to_the_trajectories(seed_run, lattice_run, which):
    _, res = seed_run if which == "seed" else lattice_run
    fig = plotting.plot_formation_profile(res, lw=2.5, c="tab:olive", ls=":")
    n, d = res.q.shape[1:]
    trajectories = fig.axes[0].lines[:n]
    for i, line in enumerate(trajectories):
        data = np.array(line.get_data_3d() if d == 3 else line.get_data()).T
        assert np.array_equal(data, res.q[:, i])
        assert line.get_linewidth() == 2.5 and line.get_linestyle() == ":"
        assert mcolors.same_color(line.get_color(), "tab:olive")


def test_plot_observer_states_forwards_kwargs_to_the_estimates(seed_run):
    _, res = seed_run
    fig = plotting.plot_observer_states(res, alpha=0.25, linewidth=2.0)
    nf, w = res.eta_hat.shape[1:]
    assert len(fig.axes) == w
    for k, ax in enumerate(fig.axes):
        *estimates, leader = ax.lines
        assert len(estimates) == nf
        for m, line in enumerate(estimates):
            assert np.array_equal(line.get_ydata(), res.eta_hat[:, m, k])
            assert line.get_alpha() == 0.25 and line.get_linewidth() == 2.0
        assert np.array_equal(leader.get_ydata(), res.eta[:, k])
        assert leader.get_alpha() is None and mcolors.same_color(leader.get_color(), "k")


def test_plot_observer_states_takes_an_array_of_axes(seed_run):
    _, res = seed_run
    w = res.eta.shape[1]
    fig, axes = plt.subplots(w, 1)
    assert plotting.plot_observer_states(res, ax=axes) is fig
    assert [len(ax.lines) for ax in axes] == [res.eta_hat.shape[1] + 1] * w


def test_plot_position_errors_forwards_kwargs(seed_run):
    _, res = seed_run
    fig = plotting.plot_position_errors(res, log=False, lw=0.5, marker="x")
    lines = fig.axes[0].lines
    assert len(lines) == res.position_error.shape[1]
    for m, line in enumerate(lines):
        assert np.array_equal(line.get_ydata(), res.position_error[:, m])
        assert line.get_linewidth() == 0.5 and line.get_marker() == "x"


def test_plot_min_distance_forwards_kwargs_to_the_simulated_distance(seed_run):
    sc, res = seed_run
    fig = plotting.plot_min_distance(res, certificate=sc.certificate(2.0), color="tab:green", lw=4)
    line = next(ln for ln in fig.axes[0].lines if ln.get_gid() == "min_distance")
    assert np.array_equal(line.get_ydata(), res.min_distance)
    assert mcolors.same_color(line.get_color(), "tab:green") and line.get_linewidth() == 4
    bound = next(ln for ln in fig.axes[0].lines if ln.get_gid() == "certified_bound")
    assert bound.get_linewidth() != 4


def test_plot_lyapunov_forwards_kwargs(seed_run):
    _, res = seed_run
    fig = plotting.plot_lyapunov(res, marker="o", lw=0.7)
    for ax, name in zip(fig.axes, ("V1", "V2")):
        (line,) = ax.lines
        assert line.get_gid() == name
        assert np.array_equal(line.get_ydata(), getattr(res, name))  # all positive here
        assert line.get_marker() == "o" and line.get_linewidth() == 0.7


def test_every_plot_function_draws_into_a_pyplot_axes(seed_run):
    sc, res = seed_run
    fig, axes = plt.subplots(2, 3)
    calls = [
        lambda ax: plotting.plot_graph(sc.formation, ax=ax),
        lambda ax: plotting.plot_formation_profile(res, ax=ax),
        lambda ax: plotting.plot_position_errors(res, ax=ax),
        lambda ax: plotting.plot_min_distance(res, ax=ax),
        lambda ax: plotting.plot_lyapunov(res, ax=ax),
    ]
    for call, ax in zip(calls, axes.flat):
        assert call(ax) is fig
        assert ax.lines or ax.collections
    assert plt.get_fignums() == [fig.number]


# --------------------------------------------------------------------------- Lyapunov


def test_an_identically_zero_V2_is_a_flat_line_on_a_linear_axis(exact_observer_run):
    res = exact_observer_run
    assert np.array_equal(res.eta_hat, np.broadcast_to(res.eta[:, None, :], res.eta_hat.shape))
    assert np.all(res.V2 == 0)
    fig = plotting.plot_lyapunov(res)
    top, bottom = fig.axes
    assert top.get_yscale() == "log"
    assert bottom.get_yscale() == "linear"
    (line,) = bottom.lines
    assert line.get_gid() == "V2" and np.array_equal(line.get_ydata(), res.V2)
    lo, hi = bottom.get_ylim()
    assert lo < 0 < hi and hi - lo >= 1  # a visible range around 0, not a zoom on nothing
    assert any("V_2 = 0$ at every sample" in t.get_text() for t in bottom.texts)
    fig.draw_without_rendering()


def test_V1_zero_to_rounding_is_drawn_as_zero(at_rest_run):
    res = at_rest_run
    # independently: the sliding variables are at rounding level against the velocities,
    # and so are the parameter estimates' errors
    assert np.abs(res.s).max() <= 1e-10 * np.abs(res.qdot).max()
    theta = np.concatenate([m.theta for m in res.scenario.model_list()])
    assert np.abs(res.theta_hat.stacked - theta).max() <= 1e-10 * np.abs(theta).max()
    assert 0 < res.V1.max() < 1e-15  # not exactly zero: would be noise on a log axis
    fig = plotting.plot_lyapunov(res)
    top = fig.axes[0]
    assert top.get_yscale() == "linear" and top.get_ylim() == (-1.0, 1.0)
    (note,) = [t for t in top.texts if "V_1 = 0$ to rounding" in t.get_text()]
    assert "10^{-" in note.get_text()  # the largest sample is named


def test_a_small_V1_with_states_far_from_zero_stays_on_a_log_axis(seed_run):
    _, res = seed_run
    fake = br.Result(
        {**{k: getattr(res, k) for k in br.Result._ARRAYS}, "theta_hat": res.theta_hat},
        res.scenario,
    )
    fake.V1 = 1e-20 * np.exp(-res.t)  # tiny, but s is not: a real value, drawn as such
    fig = plotting.plot_lyapunov(fake)
    assert fig.axes[0].get_yscale() == "log"
    assert np.allclose(fig.axes[0].lines[0].get_ydata(), fake.V1)


def test_a_zero_V2_on_a_shared_log_axis_is_named_in_the_legend(exact_observer_run):
    res = exact_observer_run
    _, ax = plt.subplots()
    plotting.plot_lyapunov(res, ax=ax)
    assert ax.get_yscale() == "log"
    v2 = next(ln for ln in ax.lines if ln.get_gid() == "V2")
    assert len(v2.get_ydata()) == 0
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("V_2 = 0$ at every sample, not on a log axis" in s for s in labels)


def test_both_zero_on_one_axes_is_linear(at_rest_run):
    res = at_rest_run
    assert np.all(res.V2 == 0)
    _, ax = plt.subplots()
    plotting.plot_lyapunov(res, ax=ax)
    assert ax.get_yscale() == "linear" and ax.get_ylim() == (-1.0, 1.0)
    assert {ln.get_gid() for ln in ax.lines} == {"V1", "V2"}


def test_plot_lyapunov_log_false_draws_the_values_linearly(seed_run):
    _, res = seed_run
    fig = plotting.plot_lyapunov(res, log=False)
    assert [ax.get_yscale() for ax in fig.axes] == ["linear", "linear"]
    assert np.array_equal(fig.axes[1].lines[0].get_ydata(), res.V2)


# --------------------------------------------------------------------------- 3-D profile


def expected_snapshots_3d(res) -> int:
    """As many snapshots as the centroid's path leaves one target size apart, 2 to 4."""
    centre = res.q.mean(axis=1)
    travel = np.linalg.norm(np.diff(centre, axis=0), axis=1).sum()
    size = np.linalg.norm(res.target[0].max(axis=0) - res.target[0].min(axis=0))
    return int(min(4, max(2, 1 + math.floor(travel / size))))


def snapshot_labels(ax) -> list[str]:
    return [t.get_text() for t in ax.texts if t.get_text().startswith("t = ")]


def test_3d_profile_chooses_snapshots_that_do_not_overlap(lattice_run):
    _, res = lattice_run
    fig = plotting.plot_formation_profile(res)
    ax = fig.axes[0]
    assert ax.name == "3d"
    count = expected_snapshots_3d(res)
    assert len(snapshot_labels(ax)) == count
    # one edge collection per snapshot: the target's edges are not drawn over them in 3-D
    assert len(ax.collections) == count
    # the snapshots' agents are drawn where the result has them
    idx = np.unique(np.round(np.linspace(0, len(res.t) - 1, count)).astype(int))
    followers = res.scenario.formation.followers
    drawn = [np.array(ln.get_data_3d()).T for ln in ax.lines if ln.get_linestyle() == "None"]
    for k in idx:
        assert any(
            p.shape == res.q[k, followers].shape and np.array_equal(p, res.q[k, followers])
            for p in drawn
        )
    fig.draw_without_rendering()


def test_snapshot_count_follows_the_travel():
    square = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 1.0]])
    size = np.linalg.norm([1.0, 1.0, 1.0])
    for travel, expected in ((0.0, 2), (1.5 * size, 2), (2.2 * size, 3), (50 * size, 4)):
        shift = np.linspace(0.0, travel, 11)[:, None, None] * np.array([1.0, 0.0, 0.0])
        q = square[None] + shift
        assert _drawing._snapshots_apart(q, q, 2, 4) == expected


def test_2d_profile_keeps_five_snapshots_and_labels_follow_the_option(seed_run):
    _, res = seed_run
    ax = plotting.plot_formation_profile(res).axes[0]
    assert len(snapshot_labels(ax)) == 5
    numbers = {t.get_text() for t in ax.texts if not t.get_text().startswith("t = ")}
    written = {int(x) for s in numbers for x in s.split(",")}
    assert written == set(range(res.q.shape[1]))
    quiet = plotting.plot_formation_profile(res, snapshots=3, labels=False).axes[0]
    assert len(snapshot_labels(quiet)) == 3
    assert all(t.get_text().startswith("t = ") for t in quiet.texts)
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="snapshots"):
            plotting.plot_formation_profile(res, snapshots=bad)


def test_many_followers_get_a_group_legend_and_the_largest_error():
    res = br.formations.lattice_scenario(8).simulate(0.02, 1e-3, 5, progress=False)
    n_f = res.position_error.shape[1]
    assert n_f > br.plotting.LEGEND_LIMIT
    with br.plotting.use_pyplot(False):
        fig = br.plotting.plot_position_errors(res)
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0] == f"each of the {n_f} followers" and len(labels) == 2
    largest = [line for line in ax.get_lines() if line.get_label().startswith("largest")]
    assert np.array_equal(largest[0].get_ydata(), res.position_error.max(axis=1))
    assert len(ax.get_lines()) == n_f + 2  # every follower, the legend's sample, the largest
