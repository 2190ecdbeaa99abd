"""``Result.animate()``: an object that plays inline in a notebook (HTML5/JS) and saves to
GIF, HTML, or MP4 where ffmpeg is present, with a bounded number of frames."""

from __future__ import annotations

import base64
import io
import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib import animation as mpl_animation
from PIL import Image

import bearingrs as br
from bearingrs import plotting


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def seed_run():
    sc = br.scenarios.seed_example()
    return sc.simulate(2.0, 1e-3, 50, progress=False)


@pytest.fixture(scope="module")
def lattice_run():
    sc = br.scenarios.lattice_3d()
    return sc.simulate(1.0, 1e-3, 100, progress=False)


def embedded_frames(html: str) -> list[bytes]:
    """The PNG frames embedded in matplotlib's player (base64 with backslash-newline line
    continuations inside a JavaScript string)."""
    found = re.findall(r'data:image/png;base64,([A-Za-z0-9+/=\\\s]+?)"', html)
    return [base64.b64decode(re.sub(r"[\\\s]", "", data)) for data in found]


def test_result_animate_plays_inline_with_every_frame_embedded(seed_run):
    before = plt.get_fignums()
    anim = seed_run.animate(max_frames=6, dpi=40)
    assert isinstance(anim, plotting.FormationAnimation)
    assert len(anim) == 6
    # evenly spaced samples from the first to the last
    assert anim.frames[0] == 0 and anim.frames[-1] == len(seed_run.t) - 1
    assert np.all(np.diff(anim.frames) > 0)
    html = anim._repr_html_()
    assert "<script" in html and "animation" in html.lower()
    frames = embedded_frames(html)
    assert len(frames) == len(anim)
    images = [np.asarray(Image.open(io.BytesIO(f)).convert("RGB")) for f in frames]
    assert len({im.shape for im in images}) == 1 and images[0].std() > 0
    assert not np.array_equal(images[0], images[-1])  # the agents move
    assert anim._repr_html_() is html  # made once
    assert plt.get_fignums() == before  # nothing left in pyplot to show a second time


def test_an_animation_is_bounded_by_max_frames(seed_run):
    long = br.scenarios.seed_example().simulate(1.0, 1e-3, 1, progress=False)
    assert len(long.t) == 1001
    assert len(long.animate()) == 100  # the default bound, not one frame a sample
    assert len(long.animate(max_frames=plotting.MAX_FRAMES)) == plotting.MAX_FRAMES
    assert len(seed_run.animate(max_frames=500)) == len(seed_run.t)  # no more than samples
    for bad in (0, -3, 2.5, True, plotting.MAX_FRAMES + 1):
        with pytest.raises(br.InvalidInput, match="max_frames"):
            seed_run.animate(max_frames=bad)
    for name in ("fps", "dpi"):
        with pytest.raises(br.InvalidInput, match=name):
            seed_run.animate(**{name: 0})


@pytest.mark.parametrize("which", ["seed", "lattice"])
def test_save_gif(seed_run, lattice_run, which, tmp_path):
    res = seed_run if which == "seed" else lattice_run
    anim = res.animate(max_frames=5, dpi=40, fps=10)
    path = anim.save(tmp_path / "formation.gif")
    assert path == tmp_path / "formation.gif"
    assert path.read_bytes()[:4] == b"GIF8"
    with Image.open(path) as gif:
        assert 1 < gif.n_frames <= 5
        assert gif.info["duration"] == pytest.approx(100, abs=1)  # 10 frames per second


def test_save_html_is_a_page_with_the_frames(seed_run, tmp_path):
    anim = seed_run.animate(max_frames=4, dpi=40)
    path = anim.save(tmp_path / "formation.html")
    assert len(embedded_frames(path.read_text())) == 4


def test_save_mp4_where_ffmpeg_is_present(seed_run, tmp_path):
    anim = seed_run.animate(max_frames=4, dpi=40)
    if mpl_animation.writers.is_available("ffmpeg"):
        path = anim.save(tmp_path / "formation.mp4")
        assert path.read_bytes()[4:8] == b"ftyp"
        assert "<video" in anim.to_html5_video()
    else:
        with pytest.raises(br.errors.OutputError, match="needs ffmpeg"):
            anim.save(tmp_path / "formation.mp4")
        assert not (tmp_path / "formation.mp4").exists()


def test_unknown_format_is_refused(seed_run, tmp_path):
    anim = seed_run.animate(max_frames=2)
    with pytest.raises(br.InvalidInput, match=r"suffix '\.png'"):
        anim.save(tmp_path / "formation.png")


def test_animate_with_a_path_writes_it(seed_run, tmp_path):
    path = seed_run.animate(path=tmp_path / "a.gif", max_frames=3, dpi=40)
    assert path == tmp_path / "a.gif" and path.read_bytes()[:4] == b"GIF8"
    same = plotting.animate(seed_run, tmp_path / "b.gif", max_frames=3, dpi=40)
    assert same.read_bytes() == path.read_bytes()  # the same frames, drawn the same way


def test_3d_frames_keep_their_axis_labels_inside_the_figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from bearingrs.plotting import _animation

    fig = Figure(figsize=(4.0, 4.0))
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=1.0)
    ax.set_box_aspect((4.0, 1.0, 1.0), zoom=1.2)
    ax.set_zlabel("$z$ (position)")
    renderer = FigureCanvasAgg(fig).get_renderer()
    box = ax.get_tightbbox(renderer)
    assert box.x0 < 0 or box.x1 > fig.bbox.width  # sticks out as laid out
    _animation._fit_inside(fig, ax)
    box = ax.get_tightbbox(renderer)
    assert 0 <= box.x0 and box.x1 <= fig.bbox.width


@pytest.mark.parametrize("suffix", [".gif", ".html"])
def test_an_unwritable_path_is_an_output_error_naming_it(seed_run, tmp_path, suffix):
    target = tmp_path / "missing" / f"formation{suffix}"
    with pytest.raises(br.errors.OutputError, match="cannot be written") as info:
        seed_run.animate(max_frames=2, dpi=20).save(target)
    assert info.value.path == str(target)
