"""The demo's bpy-free stages: each ``stage(ctx)`` runs one pipeline step on the demo data
and adds its section to ``ctx.report`` (``demo/pipeline.py`` lists them in order).

``stage_extract``: synergies from the demo C3D files, compared with the planted ones;
``stage_simulate``: the default arm driven by the planted synergies of every trial;
``stage_adapt``: the default arm, perturbed by ``defaults.DEMO['perturb']`` (+/-30 %), adapted to one 7 m throw;
``stage_optimise``: both coefficient-optimisation methods on that throw;
``stage_study``: a synthetic multi-subject study (Chapter 3).
"""

import json
from pathlib import Path

import numpy as np

from .. import defaults
from ..analysis import strategy
from ..workflows.extract_files import extract_files
from ..sim.thesis import description, model
from ..workflows.reoptimise import optimise_throw, perturb_coefficients
from ..workflows.trials import adapt_trial, rows_for_muscles, simulate_trials, start_arm
from . import data as demo_data

DEMO_PERTURB = defaults.DEMO["perturb"]  # the demo's start arm: +/- this fraction (demo only)


def match_planted(W_ref, W):
    """Cosine of each reference synergy (column) with its optimally assigned column of W
    (``analysis.strategy.similarity_matrix``, score "dot"). Returns (cosines per reference
    column, index of the matched column in W; nan / -1 where W has fewer columns)."""
    from scipy.optimize import linear_sum_assignment

    S = strategy.similarity_matrix(W_ref, W, score="dot")
    rows, cols = linear_sum_assignment(-S)
    out = np.full(S.shape[0], np.nan)
    idx = np.full(S.shape[0], -1)
    out[rows], idx[rows] = S[rows, cols], cols
    return out, idx


def _truth_W(truth):
    return rows_for_muscles(np.asarray(truth["W"], dtype=float), truth["muscles"], "ground truth")


def _demo_trial(truth):
    trials = {t["name"]: t for t in truth["trials"]}
    return trials.get(demo_data.DEMO_TRIAL) or truth["trials"][-1]


def stage_extract(ctx):
    """Extract synergies from the demo C3D files; report the recovery of the planted ones.

    The envelopes are peak-normalised per muscle, so the planted W is compared after the same
    per-muscle scaling (1 / the planted envelopes' peak, columns renormalised).
    """
    dataset = Path(ctx.data["dataset"])
    truth = ctx.data.get("truth")
    if truth is None:
        truth = demo_data.load_truth(dataset / "ground_truth.json")
    files = [dataset / t["file"] for t in truth["trials"]]
    out = ctx.out / "extract"
    path, res = extract_files(files, out, muscles=list(truth["muscles"]), seed=ctx.seed,
                              subject=truth.get("subject", {}).get("id"), log=ctx.log)
    W_true = np.asarray(truth["W"])
    peaks = np.max([(W_true @ np.asarray(t["C"])).max(axis=1) for t in truth["trials"]], axis=0)
    W_ref = W_true / peaks[:, None]
    cos, idx = match_planted(W_ref, res.W)
    ctx.data["synergies"] = path
    ctx.report["extract"] = {
        "synergies_json": str(path), "n_synergies": res.n, "rule": res.rule,
        "muscles": res.muscles, "r2": [round(x, 6) for x in res.r2],
        "vaf": [round(x, 6) for x in res.vaf], "r2_at_n": round(res.r2[res.n - 1], 6),
        "cosine_to_planted": [round(float(c), 6) for c in cos],
        "matched_synergy": [int(i) for i in idx], "seconds": round(res.seconds, 3),
        "seed": ctx.seed, "warnings": res.warnings,
    }
    ctx.log(f"extract: N = {res.n}, r2 = {res.r2[res.n - 1]:.4f}, cosine to planted "
            f"{', '.join(f'{c:.4f}' for c in cos)}")


def stage_simulate(ctx):
    """Demo: write ctx.out/arm.xml and drive it with the planted synergies of every trial."""
    truth = ctx.data["truth"]
    desc = description.default_description()
    model.export_mjcf(desc, ctx.out / "arm.xml")
    W = _truth_W(truth)
    trials = [{"name": t["name"], "C": np.asarray(t["C"]), "q": np.asarray(t["angles_rad"]).T} for t in truth["trials"]]
    result = simulate_trials(desc, W, trials, float(truth.get("mocap_rate_hz", 100.0)))
    ctx.data["arm_desc"] = desc
    ctx.data["arm_model_path"] = ctx.out / "arm.xml"
    ctx.report["simulate"] = {"model": "arm.xml", "seed": ctx.seed, "r2": result["r2"], "r2_min": result["r2_min"],
                              "realtime_factor": result["realtime_factor"],
                              "sim_seconds_median": result["sim_seconds_median"],
                              "batch_steps_per_s": result.get("batch_steps_per_s")}
    ctx.log(f"simulate: r2 {', '.join(f'{k} {v:.4f}' for k, v in result['r2'].items())}, "
            f"realtime x{result['realtime_factor']:.0f}")


def stage_adapt(ctx):
    """Demo: adapt the default arm, perturbed by +/-30 % (seeded by ctx.seed), to one 7 m throw."""
    truth = ctx.data["truth"]
    trial = _demo_trial(truth)
    W = _truth_W(truth)
    adapted, result = adapt_trial(description.default_description(), W, np.asarray(trial["C"]),
                                  np.asarray(trial["angles_rad"]).T, float(truth.get("mocap_rate_hz", 100.0)),
                                  perturb=DEMO_PERTURB, seed=ctx.seed)
    (ctx.out / "arm_adapted.json").write_text(json.dumps(adapted, indent=2))
    ctx.data["arm_desc_adapted"] = adapted
    ctx.report["adapt"] = {"trial": trial["name"], "perturb": DEMO_PERTURB, "seed": ctx.seed,
                           "r2_before": result["r2_before"], "r2_after": result["r2_after"],
                           "seconds": result["seconds"], "description": "arm_adapted.json"}
    ctx.log("adapt: r2 after " + ", ".join(f"{k} {v:.4f}" for k, v in result["r2_after"].items())
            + f" in {result['seconds']:.1f} s")


def stage_optimise(ctx):
    """Demo: both methods side by side on one throw (the adapt stage's arm when it ran).

    Start: the planted synergies with perturbed coefficients (seeded by ctx.seed); targets:
    the trial's joint angles at every frame.
    """
    truth = ctx.data["truth"]
    trial = _demo_trial(truth)
    W = _truth_W(truth)
    rate = float(truth.get("mocap_rate_hz", 100.0))
    q = np.asarray(trial["angles_rad"], dtype=float).T
    C_start = perturb_coefficients(np.asarray(trial["C"], dtype=float), ctx.seed)
    desc = ctx.data.get("arm_desc_adapted")
    desc_initial = start_arm(description.default_description(), DEMO_PERTURB, ctx.seed) if desc else None
    desc = desc or description.default_description()
    idx = np.arange(q.shape[0])
    out = optimise_throw(desc, W, C_start, idx, q, rate, ("keyframes", "stepwise"),
                         desc_initial=desc_initial, seed=ctx.seed)
    section = {"trial": trial["name"], "seed": ctx.seed, "table_4_2": out["table_4_2"],
               "start": "planted W, perturbed C (80 ms late, rescaled, noisy)"}
    for m in ("keyframes", "stepwise"):
        r = out[m]
        section[m] = {k: r[k] for k in ("r2_before", "r2_after", "seconds", "xcorr_peak", "xcorr_lag",
                                        "speedup_vs_thesis")}
    (ctx.out / "optimise.json").write_text(json.dumps(out, indent=1))
    section["details"] = "optimise.json"
    ctx.report["optimise"] = section
    ctx.log("optimise: keyframes r2 " + ", ".join(f"{k} {v:.4f}" for k, v in out["keyframes"]["r2_after"].items())
            + f" in {out['keyframes']['seconds']:.2f} s; stepwise r2 "
            + ", ".join(f"{k} {v:.3f}" for k, v in out["stepwise"]["r2_after"].items())
            + f" in {out['stepwise']['seconds']:.2f} s")


def study_report_section(result):
    """The demo report's "study" section from an analyse() result."""
    clus = result["clustering"]
    return {
        "subjects": len(result["subjects"]), "n": result["n"], "seed": result["settings"]["seed"],
        "silhouette_by_k": clus["silhouette_by_k"], "best_k": clus["best_k"],
        "best_silhouette": clus["best_silhouette"], "interpretation": clus["interpretation"],
        "w_all_vs_kmeans_dot": clus["w_all_vs_kmeans_dot"],
        "hierarchical_agreement": clus["hierarchical_agreement"],
        "energy_by_condition": result["energy_by_condition"],
        "release_speed_by_condition": result["release_speed_by_condition"],
        "release_height_by_condition": result["release_height_by_condition"],
        "r2_all": result["common"]["r2"], "seconds": round(result["seconds"], 3),
    }


def stage_study(ctx):
    """Demo stage: a synthetic study of several subjects -> OUT/study/ and report["study"]."""
    from ..analysis import study
    from . import study as demo_study

    st, truth = demo_study.make_study(n_subjects=6, trials_per_condition=6, seed=ctx.seed)
    result = study.analyse(st, seed=ctx.seed, progress=ctx.log, reference_W=truth["W"])
    paths = study.write_outputs(result, ctx.out / "study")
    section = study_report_section(result)
    planted = truth["W"]
    _, dots = strategy.match(planted, np.asarray(result["common"]["W_all"]), score="dot")
    section.update(planted_n=int(planted.shape[1]), w_all_vs_planted_dot=dots,
                   dir=str(ctx.out / "study"), figures=sorted(k for k in paths if k != "study.json"))
    ctx.report["study"] = section
    ctx.data["study"] = result
