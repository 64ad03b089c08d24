"""The blocking model: Gaussian fits (Eq. 9), LOESS surfaces, the model file, train and the figures.

Everything runs on small synthetic data (no exact engine): blocking maps are known Gaussians.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from ease_of_reach.blocking.dataset import DatasetConfig, write_manifest, write_sample
from ease_of_reach.blocking.fit import SIGMA_BOUNDS, fit_dataset, fit_gaussian, fit_sample
from ease_of_reach.blocking.loess import loess_surface
from ease_of_reach.blocking.model import BlockingModel
from ease_of_reach.errors import ErsError
from ease_of_reach.training import plot_model, samples_csv_path, train

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def grid(cells=20, spacing=0.1):
    return (np.arange(cells, dtype=float) - (cells - 1) / 2.0) * spacing


def gaussian(x, y, centre, a, sigma):
    r2 = (y[:, None] - centre[1]) ** 2 + (x[None, :] - centre[0]) ** 2
    return a * np.exp(-r2 / (2 * sigma ** 2))


def true_a(d, s):
    return 0.25 + 0.9 * s - 0.3 * (d - 0.2) + 0.4 * s * d


def true_sigma(d, s):
    return 0.06 + 0.35 * s - 0.08 * (d - 0.2)


def make_sample(index, d, s, bearing, cells=20, spacing=0.1, noise=0.0, rng=None):
    x = grid(cells, spacing)
    pos = np.array([d * np.cos(bearing), d * np.sin(bearing)])
    b = gaussian(x, x, pos, true_a(d, s), true_sigma(d, s))
    if noise:
        b = b + rng.normal(0.0, noise, b.shape)
    empty = np.full((cells, cells), 17, dtype=np.int16)
    cdgt = np.clip(np.round(empty - 17 * b), 0, 17).astype(np.int16)
    return {"index": index, "distance": d, "size": s, "bearing": bearing, "position": pos, "x": x, "y": x.copy(),
            "cdgt": cdgt, "empty_cdgt": empty, "cdgt_max_empty": 17, "blocking": b, "seconds": 0.01}


def make_dataset(out, n=30, cells=10, spacing=0.16, seed=3, noise=0.01):
    config = DatasetConfig(samples=n, seed=seed, cells=cells, spacing=spacing)
    rng = np.random.default_rng(seed)
    for i in range(n):
        d, s, b = rng.uniform(*config.distance_range), rng.uniform(*config.size_range), rng.uniform(-np.pi, np.pi)
        write_sample(out, make_sample(i, d, s, b, cells, spacing, noise, rng))
    write_manifest(out, config, set(range(n)))
    return config


# --------------------------------------------------------------------------------------------------
# Gaussian fits
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("a,sigma,centre", [(0.6, 0.18, (0.43, 0.0)), (1.1, 0.07, (-0.3, 0.55)),
                                            (0.3, 0.4, (0.2, -0.25)), (0.9, 0.12, (0.8, 0.7))])
def test_fit_recovers_a_noise_free_gaussian(a, sigma, centre):
    x = grid()
    f = fit_gaussian(x, x, gaussian(x, x, centre, a, sigma), centre)
    assert f.success and f.n_points == 400
    assert abs(f.A - a) < 0.02 and abs(f.sigma - sigma) < 0.01
    assert f.rmse < 1e-6


def test_fit_with_small_noise():
    rng = np.random.default_rng(0)
    x = grid()
    centre = (0.43 * np.cos(1.0), 0.43 * np.sin(1.0))
    b = gaussian(x, x, centre, 0.7, 0.2) + rng.normal(0, 0.02, (20, 20))
    f = fit_gaussian(x, x, b, centre)
    assert f.success
    assert abs(f.A - 0.7) < 0.05 and abs(f.sigma - 0.2) < 0.02
    assert 0.01 < f.rmse < 0.03


def test_fit_of_an_all_zero_map():
    x = grid()
    f = fit_gaussian(x, x, np.zeros((20, 20)), (0.4, 0.0))
    assert f.success and f.A == 0.0 and f.sigma == SIGMA_BOUNDS[0] and f.rmse == 0.0 and f.n_points == 400
    assert all(np.isfinite([f.A, f.sigma, f.rmse]))


def test_fit_respects_bounds():
    x = grid()
    f = fit_gaussian(x, x, gaussian(x, x, (0.0, 0.3), 3.0, 0.1), (0.0, 0.3))
    assert f.A <= 1.5 + 1e-12 and SIGMA_BOUNDS[0] <= f.sigma <= SIGMA_BOUNDS[1]


def test_obstacle_centred_fit_wins_on_obstacle_centred_data():
    rng = np.random.default_rng(1)
    samples = [make_sample(i, d, s, b, noise=0.005, rng=rng)
               for i, (d, s, b) in enumerate([(0.43, 0.21, 0.0), (0.6, 0.3, 2.0), (0.3, 0.45, -1.2)])]
    for s in samples:
        f = fit_sample(s)
        assert f["better"] == "obstacle"
        assert f["obstacle"].rmse < 0.5 * f["cup"].rmse
    table, summary = fit_dataset(samples)
    assert list(table["index"]) == [0, 1, 2]
    for k in ("distance", "size", "bearing", "A", "sigma", "rmse", "A_cup", "sigma_cup", "rmse_cup"):
        assert table[k].shape == (3,) and table[k].dtype == float
    assert summary["fraction_obstacle_better"] == 1.0
    assert summary["mean_rmse_obstacle"] < summary["mean_rmse_cup"]
    assert np.allclose(table["A"], [true_a(d, s) for d, s in zip(table["distance"], table["size"])], atol=0.02)


# --------------------------------------------------------------------------------------------------
# LOESS
# --------------------------------------------------------------------------------------------------

def _random_points(n=300, seed=2):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.2, 0.75, n), rng.uniform(0.1, 0.5, n), rng


def test_loess_recovers_a_smooth_surface():
    d, s, rng = _random_points()
    truth = lambda d, s: 0.3 + 0.5 * d - 0.8 * s + 0.4 * d * s  # noqa: E731
    z = truth(d, s) + rng.normal(0, 0.01, d.size)
    gd, gs = np.linspace(0.2, 0.75, 24), np.linspace(0.1, 0.5, 24)
    tab = loess_surface(d, s, z, gd, gs, frac=0.5)
    assert tab.shape == (24, 24)
    err = np.abs(tab - truth(gd[:, None], gs[None, :]))[2:-2, 2:-2]
    assert err.max() < 0.03


@pytest.mark.parametrize("axis", [0, 1])
def test_loess_explains_a_surface_of_one_input(axis):
    """Catches scikit-misc's 2-D layout trap: a fit of z = 3·d (or 3·s) must explain it."""
    d, s, _ = _random_points()
    z = 3 * (d if axis == 0 else s)
    gd, gs = np.linspace(0.25, 0.7, 12), np.linspace(0.15, 0.45, 12)
    tab = loess_surface(d, s, z, gd, gs, frac=0.5)
    truth = 3 * (gd[:, None] + 0 * gs[None, :] if axis == 0 else gs[None, :] + 0 * gd[:, None])
    r2 = 1 - np.sum((tab - truth) ** 2) / np.sum((truth - truth.mean()) ** 2)
    assert r2 > 0.99
    # The table is indexed [i_distance, i_size].
    assert np.allclose(tab, truth, atol=0.02)


# --------------------------------------------------------------------------------------------------
# BlockingModel
# --------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fitted():
    d, s, rng = _random_points(250, seed=5)
    y = np.column_stack([true_a(d, s), true_sigma(d, s)]) + rng.normal(0, 0.005, (d.size, 2))
    return BlockingModel(span=0.5, grid_points=24).fit(np.column_stack([d, s]), y)


def test_model_fit_predict(fitted):
    m = fitted
    assert m.A_table_.shape == m.sigma_table_.shape == (24, 24) and m.n_samples_ == 250
    assert m.distance_grid_.shape == m.size_grid_.shape == (24,)
    rng = np.random.default_rng(9)
    X = np.column_stack([rng.uniform(0.25, 0.7, 40), rng.uniform(0.15, 0.45, 40)])
    p = m.predict(X)
    assert p.shape == (40, 2)
    assert np.abs(p[:, 0] - true_a(X[:, 0], X[:, 1])).max() < 0.02
    assert np.abs(p[:, 1] - true_sigma(X[:, 0], X[:, 1])).max() < 0.02
    # Bilinear interpolation reproduces the table at its nodes.
    i, j = 5, 17
    assert np.allclose(m.predict([[m.distance_grid_[i], m.size_grid_[j]]]),
                       [[m.A_table_[i, j], m.sigma_table_[i, j]]])


def test_model_predict_clamps_outside_the_range(fitted):
    m = fitted
    d0, d1, s0, s1 = m.distance_grid_[0], m.distance_grid_[-1], m.size_grid_[0], m.size_grid_[-1]
    out = m.predict([[0.0, 0.0], [5.0, 9.0], [-1.0, 0.3], [0.5, 2.0]])
    edge = m.predict([[d0, s0], [d1, s1], [d0, 0.3], [0.5, s1]])
    assert np.allclose(out, edge)
    assert np.all(out[:, 0] >= 0) and np.all(out[:, 1] > 0)


def test_model_blocking_sums_the_obstacles(fitted):
    m = fitted
    p = np.array([[0.0, 0.5], [0.3, 0.3], [-0.2, 0.1]])
    obstacles = [((0.4, 0.0), 0.4, 0.2), ((0.0, -0.6), 0.6, 0.35)]
    params = m.predict([[0.4, 0.2], [0.6, 0.35]])
    want = sum(a * np.exp(-np.sum((p - np.array(o[0])) ** 2, axis=1) / (2 * sg ** 2))
               for o, (a, sg) in zip(obstacles, params))
    assert np.allclose(m.blocking(p, (0.0, 0.0), obstacles), want)
    assert np.array_equal(m.blocking(p, (0.0, 0.0), []), np.zeros(3))
    cup = BlockingModel.from_dict({**m.to_dict(), "centre": "cup"})
    want_cup = sum(a * np.exp(-np.sum(p ** 2, axis=1) / (2 * sg ** 2)) for a, sg in params)
    assert np.allclose(cup.blocking(p, (0.0, 0.0), obstacles), want_cup)


def test_model_save_load_round_trip(fitted, tmp_path):
    path = fitted.save(tmp_path / "m.json", provenance={"n_samples": 250, "dataset_hash": "abc", "x": np.float64(1.5)})
    d = json.loads(path.read_text())
    assert d["format"] == "ease_of_reach.blocking_model" and d["version"] == 1
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary left behind
    m = BlockingModel.load(path)
    for k in ("distance_grid_", "size_grid_", "A_table_", "sigma_table_"):
        assert np.array_equal(getattr(m, k), getattr(fitted, k))
    assert (m.span, m.grid_points, m.centre, m.n_samples_) == (0.5, 24, "obstacle", 250)
    assert m.provenance_ == {"n_samples": 250, "dataset_hash": "abc", "x": 1.5}
    X = np.array([[0.3, 0.2], [0.9, 0.05]])
    assert np.array_equal(m.predict(X), fitted.predict(X))


def _bad(d, key, value):
    d = json.loads(json.dumps(d))
    if value is _DELETE:
        del d[key]
    else:
        d[key] = value
    return json.dumps(d)


_DELETE = object()


@pytest.mark.parametrize("case,field", [
    ("missing", None), ("badjson", None), ("list", "<top level>"),
    ("format", "format"), ("noformat", "format"), ("version", "version"), ("noversion", "version"),
    ("nogrid", "distance_grid"), ("noA", "A_table"), ("nosigma", "sigma_table"), ("noprov", "provenance"),
    ("shape", "A_table"), ("shape_sigma", "sigma_table"), ("ragged", "A_table"), ("nan", "sigma_table"),
    ("inf", "A_table"), ("grid_nan", "size_grid"), ("grid_order", "distance_grid"), ("string", "A_table"),
    ("centre", "centre"), ("span", "span"), ("nsamples", "n_samples"),
])
def test_bad_model_files(fitted, tmp_path, case, field):
    good = fitted.to_dict(provenance={})
    path = tmp_path / "bad.json"
    a = good["A_table"]
    text = {
        "missing": None,
        "badjson": '{"format": "ease_of_reach.blocking_model", ',
        "list": "[1, 2]",
        "format": _bad(good, "format", "something.else"),
        "noformat": _bad(good, "format", _DELETE),
        "version": _bad(good, "version", 2),
        "noversion": _bad(good, "version", _DELETE),
        "nogrid": _bad(good, "distance_grid", _DELETE),
        "noA": _bad(good, "A_table", _DELETE),
        "nosigma": _bad(good, "sigma_table", _DELETE),
        "noprov": _bad(good, "provenance", _DELETE),
        "shape": _bad(good, "A_table", a[:-1]),
        "shape_sigma": _bad(good, "sigma_table", [r[:-2] for r in good["sigma_table"]]),
        "ragged": _bad(good, "A_table", [a[0][:-1]] + a[1:]),
        "nan": None, "inf": None, "grid_nan": None,  # built below
        "grid_order": _bad(good, "distance_grid", good["distance_grid"][::-1]),
        "string": _bad(good, "A_table", [["0.1"] * 24] + a[1:]),
        "centre": _bad(good, "centre", "table"),
        "span": _bad(good, "span", "wide"),
        "nsamples": _bad(good, "n_samples", 2.5),
    }[case]
    if case in ("nan", "inf", "grid_nan"):  # Python's json writes and reads NaN / Infinity tokens
        d = json.loads(json.dumps(good))
        if case == "nan":
            d["sigma_table"][3][4] = float("nan")
        elif case == "inf":
            d["A_table"][0][0] = float("inf")
        else:
            d["size_grid"][2] = float("nan")
        text = json.dumps(d)
    if text is not None:
        path.write_text(text)
    with pytest.raises(ErsError) as e:
        BlockingModel.load(path)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: ")
    if field is not None:
        assert msg.startswith(f"{path}: {field}: "), msg


# --------------------------------------------------------------------------------------------------
# train and plot_model on a tiny dataset on disk
# --------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("blocking")
    data = root / "data"
    make_dataset(data, n=30)
    summary = train(data, root / "model.json", span=0.8, kind="eq4")
    return root, data, summary


def test_train_writes_a_model_and_the_samples_csv(trained):
    root, data, summary = trained
    m = BlockingModel.load(root / "model.json")
    assert m.n_samples_ == 30 and m.centre == "obstacle"
    prov = m.provenance_
    assert prov["n_samples"] == 30 and len(prov["dataset_hash"]) == 64
    assert prov["grid"] == {"cells": 10, "spacing": 0.16}
    assert prov["centre_comparison"]["fraction_obstacle_better"] == 1.0
    assert "planner" in prov and "loess" in prov and {"load", "gaussian_fits", "loess", "total"} == set(prov["seconds"])
    assert summary["samples"] == 30 and summary["comparison"]["samples"] == 30
    csv_path = samples_csv_path(root / "model.json")
    assert csv_path.name == "model-samples.csv" and str(csv_path) == summary["samples_csv"]
    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == 30
    assert list(rows[0]) == ["index", "distance", "size", "bearing", "A", "sigma", "rmse", "A_cup", "sigma_cup",
                             "rmse_cup"]
    r = rows[7]
    assert abs(float(r["A"]) - true_a(float(r["distance"]), float(r["size"]))) < 0.05
    # Predictions near the truth at the training points (smooth truth, 30 noisy samples).
    X = np.array([[float(r["distance"]), float(r["size"])] for r in rows])
    p = m.predict(X)
    assert np.abs(p[:, 0] - true_a(X[:, 0], X[:, 1])).max() < 0.08


def test_train_reports_a_missing_dataset(tmp_path):
    with pytest.raises(ErsError, match="manifest.json"):
        train(tmp_path / "nothing", tmp_path / "m.json")


def test_plot_model_writes_pngs(trained, tmp_path):
    root, data, _ = trained
    notes = []
    paths = plot_model(root / "model.json", tmp_path / "figs", notes=notes)
    assert [p.name for p in paths] == ["figure5.png"] and len(notes) == 1 and "figure4" in notes[0]
    paths = plot_model(root / "model.json", tmp_path / "figs", dataset_dir=data)
    assert sorted(p.name for p in paths) == ["figure4.png", "figure5.png"]
    for p in paths:
        b = p.read_bytes()
        assert len(b) > 1000 and b[:8] == PNG_MAGIC
    assert not [p for p in (tmp_path / "figs").iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("module", ["ease_of_reach.blocking.fit", "ease_of_reach.blocking.model",
                                    "ease_of_reach.blocking.directional", "ease_of_reach.blocking.hand"])
def test_the_learning_code_loads_without_the_exact_engine(module):
    import subprocess
    import sys

    code = (f"import sys, {module}; "
            "print(' '.join(m for m in ('ompl', 'coal', 'pinocchio', 'ease_of_reach.exact') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "", f"importing {module} loads {out.strip()}"
