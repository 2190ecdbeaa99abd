"""Results as pandas and xarray tables: every number of the table is the result's own, laid
out as documented (checked by rebuilding the arrays from the table)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

import bearingrs as br


def _mixed_run() -> br.Result:
    sc = br.scenarios.heterogeneous_planar()
    return sc.simulate(0.05, 1e-3, 10, progress=False)


def test_the_dataframe_is_tidy_and_holds_the_result():
    res = _mixed_run()
    frame = res.to_dataframe()
    k, n, _ = res.q.shape
    assert isinstance(frame, pd.DataFrame) and len(frame) == k * n
    # pivot back: row (time j, agent i) holds q[j, i]
    for column, array in (
        ("x", res.q[..., 0]),
        ("vy", res.qdot[..., 1]),
        ("target_x", res.target[..., 0]),
    ):
        assert np.array_equal(frame[column].to_numpy().reshape(k, n), array)
    assert np.array_equal(frame["t"].to_numpy().reshape(k, n)[:, 0], res.t)
    assert np.array_equal(frame["error_y"].to_numpy(), (res.q - res.target)[..., 1].reshape(-1))
    errors = frame["position_error"].to_numpy().reshape(k, n)
    f = res.scenario.formation
    assert np.array_equal(errors[:, f.followers], res.position_error)
    assert np.all(errors[:, f.leaders] == 0)
    roles = frame[frame["t"] == 0].set_index("index")["role"]
    assert [roles[i] for i in f.leaders] == ["leader"] * len(f.leaders)
    assert (roles == "follower").sum() == f.n_followers
    assert list(frame["agent"][:n]) == f.agents


def test_the_dataset_has_labels_units_and_a_masked_theta_hat():
    res = _mixed_run()
    ds = res.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert list(ds["axis"].values) == ["x", "y"]
    assert np.array_equal(ds["q"].sel(axis="y").values, res.q[..., 1])
    f = res.scenario.formation
    assert list(ds["role"].values[f.leaders]) == ["leader"] * len(f.leaders)
    counts = [th.shape[1] for th in res.theta_hat]
    assert len(set(counts)) > 1, "the heterogeneous example mixes parameter counts"
    for i, th in enumerate(res.theta_hat):
        assert np.array_equal(ds["theta_hat"].values[:, i, : counts[i]], th)
        assert np.all(np.isnan(ds["theta_hat"].values[:, i, counts[i] :]))
        assert ds["theta_mask"].values[i].sum() == counts[i]
    for name, var in ds.data_vars.items():
        assert var.attrs["units"] and var.attrs["description"], name
    assert np.array_equal(ds["position_error"].values, res.position_error)
    assert list(ds["follower"].values) == f.followers


def test_three_dimensional_results_name_the_z_axis():
    res = br.scenarios.lattice_3d().simulate(0.01, 1e-3, 5, progress=False)
    assert list(res.to_xarray()["axis"].values) == ["x", "y", "z"]
    frame = res.to_dataframe()
    assert np.array_equal(frame["z"].to_numpy().reshape(res.q.shape[:2]), res.q[..., 2])
