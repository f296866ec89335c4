"""The study pipeline on the synthetic demo study: the planted structure is found."""

import json

import numpy as np
import pytest
from scipy.cluster import hierarchy, vq

from synergist.demo import study as demo_study
from synergist.analysis import plots, strategy, study

SEED = 0


@pytest.fixture(scope="module")
def demo():
    st, truth = demo_study.make_study(n_subjects=6, trials_per_condition=6, seed=SEED)
    return st, truth, study.analyse(st, seed=SEED, restarts=5, progress=None)


def test_planted_number_of_synergies_is_found(demo):
    st, truth, res = demo
    planted_n = truth["W"].shape[1]
    assert [s["sweep"]["n"] for s in res["subjects"]] == [planted_n] * len(st.subjects)
    assert res["n"] == planted_n
    clus = res["clustering"]
    assert clus["best_k"] == planted_n
    assert clus["best_silhouette"] >= 0.71 and clus["interpretation"] == "strong"
    assert len(clus["w_all_vs_kmeans_dot"]) == planted_n
    assert min(clus["w_all_vs_kmeans_dot"]) >= 0.9
    assert clus["hierarchical_agreement"] == 1.0
    _, dots = strategy.match(truth["W"], np.asarray(res["common"]["W_all"]))
    assert min(dots) >= 0.95


def test_energy_and_release_rise_with_distance(demo):
    _, _, res = demo
    conds = res["conditions"]
    energy = np.array([res["energy_by_condition"][c] for c in conds])  # conditions x N
    assert np.all(np.diff(energy, axis=0) > 0)
    v = [res["release_speed_by_condition"][c] for c in conds]
    h = [res["release_height_by_condition"][c] for c in conds]
    assert np.all(np.diff(v) > 0) and np.all(np.diff(h) > 0)
    # planted cohort means (+1.3 m/s per step) within the spread of the subjects' offsets
    planted = [demo_study.RELEASE_SPEED_MPS[c] for c in conds]
    assert v == pytest.approx(planted, abs=0.8)
    # the 2m -> 7m speed increase is significant for most subjects (6 trials each)
    sig = [s["ranksum_v"]["2m|7m"]["significant"] for s in res["subjects"]]
    assert sum(sig) >= len(sig) - 1


def test_release_speed_against_the_coefficients(demo):
    """Release speed against each common synergy's c_i features, trials pooled: the demo plants
    energy and speed rising together with the distance, so energy correlates with speed; the
    numbers are scipy.stats.spearmanr's on the reported arrays."""
    from scipy import stats as sps

    st, _, res = demo
    rv = res["release_speed_vs_coefficients"]
    n_trials = sum(len(s.trials) for s in st.subjects)
    assert rv["n_trials"] == n_trials == len(rv["release_speed_m_s"]) == len(rv["trials"])
    assert len(rv["synergies"]) == res["n"]
    for i, row in enumerate(rv["synergies"]):
        assert row["energy"]["rho"] > 0.5 and row["energy"]["p"] < 1e-3, row
        for key in ("energy", "peak", "peak_to_release_s"):
            x = [c[i] for c in rv["coefficients"][key]]
            rho, p = sps.spearmanr(x, rv["release_speed_m_s"])
            assert row[key]["rho"] == pytest.approx(rho) and row[key]["p"] == pytest.approx(p)
    f = study.analysis.coefficient_features(np.array([[0.0, 1.0, 3.0, 2.0], [2.0, 0.0, 0.0, 0.0]]), 10.0, 0.25)
    assert f["energy"].tolist() == [14.0, 4.0] and f["peak"].tolist() == [3.0, 2.0]
    assert f["peak_to_release_s"] == pytest.approx([-0.05, -0.25])


def test_clustering_matches_scipy_run_directly(demo):
    _, _, res = demo
    clus = res["clustering"]
    pool = np.asarray(clus["pool"])
    settings = res["settings"]
    for k in (2, 3):
        runs = [vq.kmeans2(pool, k, iter=strategy.KMEANS_ITERATIONS, minit="++", seed=SEED + r) for r in range(settings["kmeans_restarts"])]
        runs = [(c, lab) for c, lab in runs if np.unique(lab).size == k]
        cents, labels = min(runs, key=lambda cl: np.sum((pool - cl[0][cl[1]]) ** 2))
        from sklearn.metrics import silhouette_score

        assert clus["silhouette_by_k"][str(k)] == pytest.approx(silhouette_score(pool, labels))
        assert sorted(clus["sizes_by_k"][str(k)]) == sorted(np.bincount(labels).tolist())
    Z = hierarchy.linkage(pool, method="average", metric="euclidean")
    assert np.asarray(clus["linkage"]) == pytest.approx(Z)
    assert clus["dendrogram"]["leaves"] == hierarchy.dendrogram(Z, no_plot=True)["leaves"]
    # W_kmeans: unit-norm mean of each k = N cluster
    labels = np.asarray(clus["labels_at_n"])
    for i in range(res["n"]):
        mean = pool[labels == i].mean(axis=0)
        assert np.asarray(clus["W_kmeans"])[:, i] == pytest.approx(mean / np.linalg.norm(mean))


def test_coefficients_and_cross_correlations(demo):
    _, _, res = demo
    n, pts = res["n"], res["settings"]["points"]
    for c in res["conditions"]:
        mean = np.asarray(res["common"]["coefficients"][c]["mean"])
        assert mean.shape == (n, pts) and np.all(np.asarray(res["common"]["coefficients"][c]["sd"]) >= 0)
    # shared shapes across subjects and distances: high correlation at short lags (Tables 3.7-3.8)
    for per_syn in res["common"]["xcorr_subjects"].values():
        for entry in per_syn:
            assert entry["corr_mean"] > 0.9 and abs(entry["lag_mean"]) < 0.1
    for entry in res["common"]["xcorr_conditions_summary"]:
        assert entry["corr_mean"] > 0.95
    # the subset's synergies are preserved in the full set (Tables 3.4-3.5)
    assert min(res["subsets"]["Set4"]["rho_mean"]) > 0.9


def test_parallel_equals_sequential():
    st, _ = demo_study.make_study(n_subjects=3, trials_per_condition=2, seed=3)
    a = study.analyse(st, n=2, seed=1, restarts=2, workers=1, progress=None)
    b = study.analyse(st, n=2, seed=1, restarts=2, workers=2, progress=None)
    for res in (a, b):
        res.pop("seconds")
        for s in res["subjects"]:
            s.pop("seconds")
        res["settings"].pop("workers")
    assert _leaves(a)[0] == _leaves(b)[0]  # same structure, strings and integers
    assert np.allclose(_leaves(a)[1], _leaves(b)[1], rtol=1e-9, atol=1e-12)  # BLAS threads may round
    assert a["settings"]["seed"] == 1


def _leaves(obj, path=""):
    """(sorted exact leaves, float leaves in key order) of a JSON-like result."""
    exact, floats = [], []
    if isinstance(obj, dict):
        for k in sorted(obj):
            e, f = _leaves(obj[k], f"{path}/{k}")
            exact += e
            floats += f
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            e, f = _leaves(v, f"{path}/{i}")
            exact += e
            floats += f
    elif isinstance(obj, float):
        floats.append(obj)
        exact.append(path)
    else:
        exact.append((path, obj))
    return exact, floats


def test_outputs_json_and_figures(demo, tmp_path):
    _, _, res = demo
    paths = study.write_outputs(res, tmp_path)
    saved = json.loads((tmp_path / "study.json").read_text())
    assert saved["clustering"]["best_k"] == res["clustering"]["best_k"]
    assert saved["settings"]["seed"] == SEED
    expected = {"r2_vs_n", "vaf_vs_n", "w_all", "c1_by_condition", "c2_by_condition", "energy_by_condition",
                "silhouette_vs_k", "dendrogram", "release_speed", "release_height"}
    assert expected <= set(paths)
    for name in expected:
        img = plots.read_png(paths[name])
        assert img.shape[2] == 4 and img.shape[0] > 100
        rgb = img[..., :3].astype(int)
        coloured = np.abs(rgb - rgb.mean(axis=2, keepdims=True)).max(axis=2) > 40
        assert coloured.sum() > 50, name  # something was drawn in colour
    assert saved["figures"]["dendrogram"] == "dendrogram.png"


def test_demo_stage_writes_the_report_section(tmp_path):
    from types import SimpleNamespace

    from synergist.demo import core_stages

    ctx = SimpleNamespace(out=tmp_path, seed=2, report={}, data={}, log=lambda msg: None)
    core_stages.stage_study(ctx)
    sec = ctx.report["study"]
    assert sec["best_k"] == sec["planted_n"] == 2 and sec["seed"] == 2
    assert set(sec["silhouette_by_k"]) >= {"2", "3"} and sec["silhouette_by_k"]["2"] >= 0.71
    assert min(sec["w_all_vs_kmeans_dot"]) >= 0.9 and min(sec["w_all_vs_planted_dot"]) >= 0.95
    for key in ("energy_by_condition", "release_speed_by_condition"):
        assert list(sec[key]) == ["2m", "4m", "7m"]
    assert (tmp_path / "study" / "study.json").is_file() and (tmp_path / "study" / "dendrogram.png").is_file()


def test_blas_runs_one_thread_while_the_pool_is_busy():
    """threadpoolctl (not a ctypes hack): inside the pool's context every BLAS library numpy
    loaded runs one thread, and the count is restored afterwards."""
    from threadpoolctl import threadpool_info

    from synergist.analysis.study import analysis as study_analysis

    np.ones((4, 4)) @ np.ones((4, 4))  # numpy's BLAS is loaded
    before = [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    assert before
    with study_analysis._single_thread_blas():
        assert all(i["num_threads"] == 1 for i in threadpool_info() if i["user_api"] == "blas")
    assert [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"] == before
