"""``synergist study MANIFEST --out DIR``: the thesis's Chapter 3 study tools on a manifest.

Writes DIR/study.json (per subject r2/VAF vs N, W_s, release features and rank-sum tests,
coefficients per condition with energy and cross-correlations; the common strategy by NMF on
all trials (W_All) and by k-means++ / hierarchical clustering of the subjects' synergies
(W_kmeans, silhouette per k, dendrogram)) and the PNG plots. ``--demo N`` runs a synthetic
study of N subjects instead of a manifest (``demo.study``). MANIFEST may be a batch's
``DIR/batch.json`` (``synergist batch`` over a study manifest): the study then runs on the
batch's results, each trial's activations.csv (or synergies.json) and hand marker
(``workflows.batch_study``).
"""

HELP = "multi-subject study (Chapter 3): release features, synergies per condition, common strategy"


def add_arguments(parser):
    parser.add_argument("manifest", nargs="?", help="study manifest (.csv or .toml), or a batch's DIR/batch.json")
    parser.add_argument("--out", required=True, help="output folder (study.json and PNG plots)")
    parser.add_argument("--n", type=int, default=None, help="number of synergies (default: by rule)")
    parser.add_argument("--n-max", type=int, default=None, help="largest N of the sweep (default min(D-1, 5))")
    parser.add_argument("--rule", default="slope", choices=["slope", "vaf", "mse"], help="model-order rule")
    parser.add_argument("--restarts", type=int, default=10, help="NMF restarts per model (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of NMF and k-means (default 0)")
    parser.add_argument("--workers", type=int, default=None, help="parallel workers (default: CPU count)")
    parser.add_argument("--executor", default="auto", choices=["auto", "thread", "process"],
                        help="auto: processes under python -m synergist (1.7x faster on 2 cores, "
                             "bench/study.py), threads inside a Blender binary")
    parser.add_argument("--no-plots", action="store_true", help="write study.json only")
    parser.add_argument("--demo", type=int, default=None, metavar="SUBJECTS",
                        help="analyse a synthetic study of SUBJECTS subjects instead of a manifest")


def run(args):
    from ..demo import study as demo_study
    from ..analysis import study
    from ..errors import SynergistError

    if args.demo:
        st, _ = demo_study.make_study(n_subjects=args.demo, seed=args.seed)
    elif args.manifest:
        from ..workflows import batch_study

        if batch_study.is_batch_index(args.manifest):
            st = batch_study.study_from_batch(args.manifest)
        else:
            st = study.read_manifest(args.manifest)
    else:
        raise SynergistError("give a MANIFEST (.csv or .toml) or --demo SUBJECTS")
    executor = args.executor
    if executor == "auto":
        import os
        import sys

        executor = "process" if os.path.basename(sys.executable).startswith("python") else "thread"
    result = study.analyse(st, n=args.n, n_max=args.n_max, rule=args.rule, restarts=args.restarts,
                           seed=args.seed, workers=args.workers, executor=executor)
    paths = study.write_outputs(result, args.out, figures=not args.no_plots)
    clus = result["clustering"]
    print(f"N = {result['n']}; best k = {clus['best_k']} (silhouette {clus['best_silhouette']:.3f}, "
          f"{clus['interpretation']}); W_All . W_kmeans = "
          f"{', '.join(f'{d:.3f}' for d in clus['w_all_vs_kmeans_dot'])}")
    rv = result.get("release_speed_vs_coefficients") or {}
    for row in rv.get("synergies", []):  # Spearman's rho (p) of the release speed with each c_i feature
        cells = [f"{k} {row[k]['rho']:+.2f} (p {row[k]['p']:.2g})" if row[k]["rho"] is not None else f"{k} n/a"
                 for k in ("energy", "peak", "peak_to_release_s")]
        print(f"release speed vs c{row['synergy']} over {rv['n_trials']} trials: " + ", ".join(cells))
    print(f"wrote {paths['study.json']} and {len(paths) - 1} plots")
    return 0
