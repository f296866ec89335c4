"""Chapter 3 of the thesis on a :class:`Study`: :func:`analyse` (bpy-free).

Subjects are analysed concurrently (a thread pool: the heavy parts are numpy/scipy kernels
that release the GIL, or a forked process pool); while a pool is busy, ``threadpoolctl``
limits the BLAS libraries to one thread each so that workers x BLAS threads do not
oversubscribe the cores. ``progress`` receives one line per finished step.
"""

import concurrent.futures as cf
import contextlib
import os
import time

import numpy as np

from ...errors import SynergistError
from .. import kinematics, stats, strategy
from .loading import load_trial
from .writing import jsonable

def _normalised_A(subject, muscles):
    """Each muscle scaled by its peak over all of the subject's trials (thesis 2: per subject)."""
    mats = []
    for t in subject.trials:
        A = np.asarray(t.A, dtype=float)
        if A.ndim != 2 or A.shape[0] != len(muscles):
            raise SynergistError(f"subject {subject.name} trial {t.name}: A has shape {A.shape}, "
                                 f"expected {len(muscles)} muscles x samples")
        mats.append(np.clip(A, 0.0, None))
    peak = np.max([m.max(axis=1) for m in mats], axis=0)
    for i, p in enumerate(peak):
        if not p > 0:
            raise SynergistError(f"subject {subject.name}: muscle {muscles[i]} is zero in every trial")
    return [m / peak[:, None] for m in mats]


def _split(C, lengths):
    return np.split(C, np.cumsum(lengths)[:-1], axis=1)


def _per_condition(Cs, conds, conditions, points):
    """Time-normalised mean/SD, Eq 3.8 energy and per-trial energies of coefficient trials."""
    out = {}
    for cond in conditions:
        trials = [c for c, k in zip(Cs, conds) if k == cond]
        tn = np.stack([stats.time_normalise(c, points) for c in trials])  # trials x N x points
        per_trial = np.array([np.sum(c * c, axis=1) for c in trials])  # trials x N
        out[cond] = {"mean": tn.mean(axis=0), "sd": tn.std(axis=0, ddof=1),
                     "energy": stats.energy(trials), "trial_energy": per_trial}
    return out


def _xcorr_between(curves_by_cond, n):
    """Table 3.6-style: peak cross-correlation and lag between conditions, per synergy."""
    return [stats.xcorr_pairs({c: v[i] for c, v in curves_by_cond.items()}) for i in range(n)]


def _subject_job(s, study, n_max, rule, restarts, seed, nmf_kw):
    from .. import nmf

    t0 = time.perf_counter()
    for t in s.trials:
        if t.A is None:
            load_trial(t, s, study)
    mats = _normalised_A(s, study.muscles)
    A = np.concatenate(mats, axis=1)
    sw = nmf.sweep(A, n_max, rule=rule, restarts=restarts, seed=seed, **nmf_kw)
    releases = {}
    for t in s.trials:
        if t.hand_m is None:
            raise SynergistError(f"subject {s.name} trial {t.name}: no hand-marker trajectory")
        try:
            rel = kinematics.release(t.hand_m, t.marker_rate_hz, s.height_m)
        except SynergistError as exc:
            raise SynergistError(f"subject {s.name} trial {t.name}: {exc}") from None
        releases.setdefault(t.condition, []).append((t.name, rel))
    return {"mats": mats, "sweep": sw, "releases": releases, "seconds": time.perf_counter() - t0}


def _subset_job(mats, idx, n, restarts, seed, nmf_kw):
    from .. import nmf

    return nmf.factorise(np.concatenate([m[idx] for m in mats], axis=1), n, restarts=restarts,
                         seed=seed, **nmf_kw)[0]


def _factorise_job(A, k, restarts, seed, nmf_kw):
    from .. import nmf

    return nmf.factorise(A, k, restarts=restarts, seed=seed, **nmf_kw)


def _sweep_result(models, rule):
    """An nmf.SweepResult from the models N = 1..len(models), as nmf.sweep builds it."""
    from .. import nmf

    infos = [m[2] for m in models]
    r2, vaf = [i["r2"] for i in infos], [i["vaf"] for i in infos]
    chosen = nmf.choose_order(r2, vaf, rule)
    return nmf.SweepResult(n=chosen, W=models[chosen - 1][0], C=models[chosen - 1][1], rule=rule, r2=r2,
                           vaf=vaf, r2_muscle=[i["r2_muscle"] for i in infos],
                           vaf_muscle=[i["vaf_muscle"] for i in infos], loss=[i["loss"] for i in infos],
                           models=models)


def _single_thread_blas():
    """A context in which the BLAS / OpenMP libraries numpy and scipy loaded run one thread
    each (``threadpoolctl.threadpool_limits``), so that pool workers x BLAS threads do not
    oversubscribe the cores; restored on exit. A no-op where threadpoolctl finds no library."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1)


NMF_DEFAULTS = {"tol": 1e-4}  # stop at a relative loss decrease < 1e-4 per iteration


def analyse(study, n=None, n_max=None, rule="slope", restarts=10, seed=0, ks=None, points=101,
            kmeans_restarts=10, standardise="unit", workers=None, executor="thread", progress="print",
            nmf_kw=None, reference_W=None):
    """Chapter 3 on a study; returns a JSON-ready dict.

    - n: the common number of synergies (default: the most frequent per-subject choice of
      ``rule`` over N = 1..n_max; n_max defaults to min(muscles - 1, 5), below the six muscles
      of the character); ``restarts`` / ``seed`` / ``nmf_kw`` go to the NMF (``nmf_kw``
      defaults to :data:`NMF_DEFAULTS`: on the demo study r2 agrees with tol 1e-6 to 4
      decimals, several times faster).
    - workers / executor: subjects run concurrently in a pool of ``workers`` (default the CPU
      count) threads ("thread") or processes ("process", forked; not inside Blender).
    - ks: k values of the k-means sweep (default 2..min(10, pool size - 1)).
    - points: samples of the time-normalised coefficients (0..100 % of the throw).
    - reference_W (muscles x N): orders W_All's synergies by best match to these columns
      (e.g. agonist first); by default they go by decreasing energy of C_All.

    Sections: subjects (per subject: sweep r2/vaf, chosen N, W_s, release features per trial,
    Eq 3.1 vector, rank-sum tests of v and h and of energy between conditions, coefficient
    means/SD/energy, Table 3.6 cross-correlations), kinematics (Eq 3.2 vector and the
    task-space clustering), common (method 1: W_All, r2, C_All means/SD per condition, energy,
    Tables 3.7-3.8), clustering (method 2: silhouette_by_k, best_k, W_kmeans, the dendrogram,
    w_all_vs_kmeans_dot), subsets (Tables 3.4-3.5) and the settings with the seed.
    """
    say = (lambda msg: print(msg, flush=True)) if progress == "print" else (progress or (lambda msg: None))
    t_start = time.perf_counter()
    study.validate()
    muscles, conditions = list(study.muscles), list(study.conditions)
    D = len(muscles)
    if D < 2:
        raise SynergistError(f"{study.source or 'study ' + study.name}: need at least 2 muscles, got {D}")
    n_max = int(n_max or min(D - 1, 5))
    if n is not None:
        n = int(n)
        if not 1 <= n < D:
            raise SynergistError(f"study {study.name}: n = {n} synergies must be in 1..{D - 1}")
        n_max = max(n_max, n)
    n_max = min(n_max, D)
    if rule == "slope" and n_max < 3:
        rule = "vaf"
    nmf_kw = dict(NMF_DEFAULTS if nmf_kw is None else nmf_kw)
    workers = int(workers or os.cpu_count() or 1)

    say(f"study {study.name}: {len(study.subjects)} subjects, "
        f"{sum(len(s.trials) for s in study.subjects)} trials, {D} muscles, {workers} workers")
    if executor == "process":
        import multiprocessing

        pool_ctx = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))
    elif executor == "thread":
        pool_ctx = cf.ThreadPoolExecutor(max_workers=workers)
    else:
        raise SynergistError(f"executor {executor!r}: use 'thread' or 'process'")
    with pool_ctx as pool, (_single_thread_blas() if workers > 1 else contextlib.nullcontext()):
        futures = {pool.submit(_subject_job, s, study, n_max, rule, restarts, seed, nmf_kw): s
                   for s in study.subjects}
        jobs = {}
        for fut in cf.as_completed(futures):
            s = futures[fut]
            jobs[s.name] = fut.result()
            say(f"  subject {s.name}: N = {jobs[s.name]['sweep'].n} "
                f"(r2 {jobs[s.name]['sweep'].r2[jobs[s.name]['sweep'].n - 1]:.3f}) "
                f"in {jobs[s.name]['seconds']:.1f} s [{len(jobs)}/{len(futures)}]")
        chosen = [jobs[s.name]["sweep"].n for s in study.subjects]
        if n is None:
            counts = np.bincount(chosen)
            n = int(np.argmax(counts))  # the most frequent order; ties go to the smaller N
        # Method 1 (d'Avella 2003): NMF on every trial of every subject, and the subsets.
        A_all = np.concatenate([np.concatenate(jobs[s.name]["mats"], axis=1) for s in study.subjects], axis=1)
        # One job per model order, so that the largest factorisation uses every worker.
        fut_all = [pool.submit(_factorise_job, A_all, k, restarts, seed, nmf_kw) for k in range(1, n_max + 1)]
        fut_sub = {name: [pool.submit(_subset_job, jobs[s.name]["mats"], [muscles.index(m) for m in sub],
                                      n, restarts, seed, nmf_kw) for s in study.subjects]
                   for name, sub in study.subsets.items() if n < len(sub)}
        sweep_all = _sweep_result([f.result() for f in fut_all], rule)
        say(f"  all subjects: N = {sweep_all.n} by {rule}, using N = {n} "
            f"(r2 {sweep_all.r2[n - 1]:.3f}) [{A_all.shape[1]} samples]")
        subset_W = {name: [f.result() for f in fs] for name, fs in fut_sub.items()}
    W_all, C_all, info_all = sweep_all.model(n)
    if reference_W is not None:
        ref = np.asarray(reference_W, dtype=float)
        if ref.shape != W_all.shape:
            raise SynergistError(f"reference_W has shape {ref.shape}, expected {W_all.shape} (muscles x N)")
        order, _ = strategy.match(ref, W_all, score="dot")
        W_all, C_all = W_all[:, order], C_all[order]

    result = {"name": study.name, "source": study.source, "muscles": muscles, "conditions": conditions,
              "n": n, "settings": {"seed": seed, "n_max": n_max, "rule": rule, "restarts": restarts,
                                   "points": points, "kmeans_restarts": kmeans_restarts,
                                   "kmeans_iterations": strategy.KMEANS_ITERATIONS,
                                   "standardise": standardise, "workers": workers,
                                   "executor": executor, "nmf": nmf_kw}}
    # Per subject: W_s ordered like W_All, coefficients per condition, kinematics.
    subjects, W_pool, pool_names = [], [], []
    C_all_trials = _split(C_all, [m.shape[1] for s in study.subjects for m in jobs[s.name]["mats"]])
    offset = 0
    common_by_subject = {}
    for s in study.subjects:
        job = jobs[s.name]
        W_s, C_s, info_s = job["sweep"].model(n)
        order, dots = strategy.match(W_all, W_s, score="dot")
        W_s, C_s = W_s[:, order], C_s[order]
        lengths = [m.shape[1] for m in job["mats"]]
        conds = [t.condition for t in s.trials]
        per = _per_condition(_split(C_s, lengths), conds, conditions, points)
        mine = C_all_trials[offset:offset + len(s.trials)]
        offset += len(s.trials)
        common_by_subject[s.name] = _per_condition(mine, conds, conditions, points)
        rel = job["releases"]
        feats = kinematics.feature_vector({c: [r for _, r in rel[c]] for c in conditions}, conditions)
        for i in range(n):
            W_pool.append(W_s[:, i])
            pool_names.append(f"{s.name} W{i + 1}")
        subjects.append({
            "name": s.name, "height_m": s.height_m, "mass_kg": s.mass_kg, "trials": len(s.trials),
            "sweep": {"n": job["sweep"].n, "rule": rule, "r2": job["sweep"].r2, "vaf": job["sweep"].vaf},
            "r2": info_s["r2"], "W": W_s, "dot_with_W_all": dots,
            "release": {c: [{"trial": name, "t_rel_s": r.t_rel_s, "v_mps": r.v_mps, "h_ratio": r.h_ratio}
                            for name, r in rel[c]] for c in conditions},
            "features": feats,
            "ranksum_v": stats.ranksum_pairs({c: [r.v_mps for _, r in rel[c]] for c in conditions}),
            "ranksum_h": stats.ranksum_pairs({c: [r.h_ratio for _, r in rel[c]] for c in conditions}),
            "coefficients": {c: {"mean": per[c]["mean"], "sd": per[c]["sd"]} for c in conditions},
            "energy": {c: per[c]["energy"] for c in conditions},
            "ranksum_energy": [stats.ranksum_pairs({c: per[c]["trial_energy"][:, i] for c in conditions})
                               for i in range(n)],
            "xcorr_conditions": _xcorr_between({c: per[c]["mean"] for c in conditions}, n),
            "seconds": job["seconds"],
        })
    result["subjects"] = subjects
    result["kinematics"] = _kinematics_all(subjects, conditions, seed, kmeans_restarts)
    result["common"] = _method1(W_all, info_all, sweep_all, common_by_subject, study, conditions, n)
    say(f"  method 1: W_All r2 {info_all['r2']:.3f}")
    result["clustering"] = _method2(np.array(W_pool), pool_names, W_all, n, ks, seed, kmeans_restarts, standardise)
    clus = result["clustering"]
    say(f"  method 2: best k = {clus['best_k']} (silhouette {clus['best_silhouette']:.3f}, "
        f"{clus['interpretation']}), W_All . W_kmeans = {np.round(clus['w_all_vs_kmeans_dot'], 3).tolist()}")
    result["subsets"] = _subsets(subset_W, study, subjects, n)
    result["release_speed_vs_coefficients"] = _release_vs_coefficients(study, jobs, C_all_trials, n)
    result["release_speed_by_condition"] = dict(result["kinematics"]["all"]["v_mps"])
    result["release_height_by_condition"] = dict(result["kinematics"]["all"]["h_ratio"])
    result["energy_by_condition"] = {c: result["common"]["energy"][c]["mean"] for c in conditions}
    result["seconds"] = time.perf_counter() - t_start
    say(f"study {study.name}: done in {result['seconds']:.1f} s")
    return jsonable(result)


COEFFICIENT_FEATURES = ("energy", "peak", "peak_to_release_s")


def coefficient_features(C, rate_hz, t_rel_s):
    """Per synergy (rows of C, N x T at ``rate_hz`` Hz): energy (sum c^2, Eq 3.8's per trial), peak
    (max c_i) and the time of that peak relative to release (s; negative before it)."""
    C = np.asarray(C, dtype=float)
    k = np.argmax(C, axis=1)
    return {"energy": np.sum(C * C, axis=1), "peak": C.max(axis=1), "peak_to_release_s": k / float(rate_hz) - t_rel_s}


def _release_vs_coefficients(study, jobs, C_trials, n):
    """Release speed against the c_i features of the common synergies (W_All's C), trials pooled over
    subjects and conditions: Spearman's rank correlation (scipy.stats.spearmanr) per synergy and
    feature, None below 4 trials or for a constant feature."""
    from scipy import stats as sps

    v, feats, names = [], {f: [] for f in COEFFICIENT_FEATURES}, []
    k = 0
    for s in study.subjects:
        rel = {name: r for pairs in jobs[s.name]["releases"].values() for name, r in pairs}
        for t in s.trials:
            r = rel[t.name]
            f = coefficient_features(C_trials[k], t.rate_hz, r.t_rel_s)
            for key in COEFFICIENT_FEATURES:
                feats[key].append(f[key])
            v.append(r.v_mps)
            names.append(f"{s.name}/{t.name}")
            k += 1
    v = np.asarray(v, dtype=float)
    out = []
    for i in range(n):
        row = {"synergy": i + 1}
        for key in COEFFICIENT_FEATURES:
            x = np.array([f[i] for f in feats[key]], dtype=float)
            if v.size < 4 or np.ptp(x) == 0 or np.ptp(v) == 0:
                row[key] = {"rho": None, "p": None}
            else:
                rho, p = sps.spearmanr(x, v)
                row[key] = {"rho": float(rho), "p": float(p)}
        out.append(row)
    return {"method": "Spearman rank correlation (scipy.stats.spearmanr) of the release speed (m/s) with "
                      "each common synergy's c_i feature, trials pooled over subjects and conditions",
            "features": {"energy": "sum of c_i^2 over the trial (Eq 3.8, per trial)", "peak": "max c_i",
                         "peak_to_release_s": "time of the c_i peak minus the release time (s)"},
            "n_trials": int(v.size), "trials": names, "release_speed_m_s": v.tolist(),
            "coefficients": {key: [[float(f[i]) for i in range(n)] for f in feats[key]] for key in COEFFICIENT_FEATURES},
            "synergies": out}


def _kinematics_all(subjects, conditions, seed, kmeans_restarts):
    feats = [s["features"] for s in subjects]
    out = {"all": kinematics.feature_vector_all(feats, conditions)}
    # Task-space strategy (3.6.2.1): cluster the subjects' Eq 3.1 vectors, z-scored per feature.
    X = np.array([f["vector"] for f in feats])
    if X.shape[0] >= 4:
        sd = X.std(axis=0, ddof=1)
        Z = (X - X.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
        sweep = strategy.kmeans_sweep(Z, range(2, min(6, X.shape[0])), seed=seed, restarts=kmeans_restarts)
        h = strategy.hierarchical(Z)
        out["clustering"] = {"silhouette_by_k": {str(k): v["silhouette"] for k, v in sweep["by_k"].items()},
                             "sizes_by_k": {str(k): v["sizes"] for k, v in sweep["by_k"].items()},
                             "best_k": sweep["best_k"], "best_silhouette": sweep["best_silhouette"],
                             "interpretation": sweep["interpretation"],
                             "single_strategy": sweep["best_silhouette"] < 0.71,
                             "dendrogram": h["dendrogram"], "heights": h["heights"]}
    return out


def _method1(W_all, info_all, sweep_all, by_subject, study, conditions, n):
    names = [s.name for s in study.subjects]
    coeff, energy, inter_subject = {}, {}, {}
    for c in conditions:
        means = np.stack([by_subject[s][c]["mean"] for s in names])  # subjects x N x points
        coeff[c] = {"mean": means.mean(axis=0), "sd": means.std(axis=0, ddof=1) if len(names) > 1 else 0 * means[0],
                    "by_subject": means}
        e = np.stack([by_subject[s][c]["energy"] for s in names])
        energy[c] = {"mean": e.mean(axis=0), "sd": e.std(axis=0, ddof=1) if len(names) > 1 else 0 * e[0],
                     "by_subject": e}
        # Table 3.7: between every pair of subjects' mean c_i at this condition.
        if len(names) > 1:
            per_syn = []
            for i in range(n):
                pairs = stats.xcorr_pairs({s: means[k, i] for k, s in enumerate(names)})
                corr = [p["corr"] for p in pairs.values()]
                lag = [p["lag"] for p in pairs.values()]
                per_syn.append({"corr_mean": float(np.mean(corr)), "corr_sd": stats.mean_sd(corr)[1],
                                "lag_mean": float(np.mean(lag)), "lag_sd": stats.mean_sd(lag)[1]})
            inter_subject[c] = per_syn
    # Table 3.8: C_bar_All (mean over subjects) between conditions.
    inter_condition = _xcorr_between({c: coeff[c]["mean"] for c in conditions}, n)
    summary = []
    for i in range(n):
        corr = [p["corr"] for p in inter_condition[i].values()]
        lag = [p["lag"] for p in inter_condition[i].values()]
        summary.append({"corr_mean": float(np.mean(corr)), "corr_sd": stats.mean_sd(corr)[1],
                        "lag_mean": float(np.mean(lag)), "lag_sd": stats.mean_sd(lag)[1]})
    ranks = [stats.ranksum_pairs({c: energy[c]["by_subject"][:, i] for c in conditions}) for i in range(n)] \
        if len(names) > 1 else None
    return {"W_all": W_all, "r2": info_all["r2"], "vaf": info_all["vaf"],
            "sweep": {"n": sweep_all.n, "r2": sweep_all.r2, "vaf": sweep_all.vaf},
            "coefficients": {c: {"mean": coeff[c]["mean"], "sd": coeff[c]["sd"]} for c in conditions},
            "coefficients_by_subject": {c: coeff[c]["by_subject"] for c in conditions},
            "energy": energy, "ranksum_energy_subjects": ranks, "xcorr_subjects": inter_subject,
            "xcorr_conditions": inter_condition, "xcorr_conditions_summary": summary}


def _method2(W_pool, pool_names, W_all, n, ks, seed, kmeans_restarts, standardise):
    X = strategy.standardise(W_pool.T, standardise).T  # rows: standardised w_i
    unit = strategy.standardise(W_pool.T, "unit").T
    ks = list(ks) if ks is not None else list(range(2, min(10, X.shape[0] - 1) + 1))
    sweep = strategy.kmeans_sweep(X, ks, seed=seed, restarts=kmeans_restarts)
    h = strategy.hierarchical(X, k=n if n >= 2 else None)
    out = {"pool_names": pool_names, "pool": X, "ks": ks,
           "silhouette_by_k": {str(k): v["silhouette"] for k, v in sweep["by_k"].items()},
           "silhouette_per_cluster_by_k": {str(k): v["per_cluster"] for k, v in sweep["by_k"].items()},
           "sizes_by_k": {str(k): v["sizes"] for k, v in sweep["by_k"].items()},
           "best_k": sweep["best_k"], "best_silhouette": sweep["best_silhouette"],
           "interpretation": sweep["interpretation"], "linkage": h["linkage"], "dendrogram": h["dendrogram"],
           "heights": h["heights"], "hierarchical_labels_at_n": h["labels"]}
    if n in sweep["by_k"]:
        labels = np.asarray(sweep["by_k"][n]["labels"])
        # W_kmeans: the clusters' mean unit-norm synergy (= the centroids for 'unit'), matched to W_All.
        W_km = strategy.standardise(np.stack([unit[labels == c].mean(axis=0) for c in range(n)], axis=1))
        order, dots = strategy.match(W_all, W_km, score="dot")
        relabel = {old: new for new, old in enumerate(order)}
        out.update(W_kmeans=W_km[:, order], w_all_vs_kmeans_dot=dots, labels_at_n=[relabel[c] for c in labels],
                   hierarchical_agreement=strategy.label_agreement(labels, h["labels"]))
    else:
        out.update(W_kmeans=None, w_all_vs_kmeans_dot=[], labels_at_n=None, hierarchical_agreement=None)
    return out


def _subsets(subset_W, study, subjects, n):
    out = {}
    for name, Ws in subset_W.items():
        sub = study.subsets[name]
        rhos = []
        for W_sub, s in zip(Ws, subjects):
            _, rho = strategy.subset_similarity(W_sub, sub, np.asarray(s["W"]), study.muscles)
            rhos.append(rho)
        rhos = np.array(rhos)
        out[name] = {"muscles": sub, "rho_by_subject": rhos, "rho_mean": rhos.mean(axis=0)}
    return out
