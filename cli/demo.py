"""``synergist demo``: the whole pipeline on the embedded demo data (``demo/pipeline.py``).

Writes ``OUT/data/`` (the demo C3D files and ground_truth.json), ``OUT/demo.blend``,
``OUT/report.json`` and the plots.
"""

HELP = "run the whole pipeline on the embedded demo data and write a .blend and report.json"


def add_arguments(parser):
    parser.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the demo data (default 0)")
    parser.add_argument("--only", default=None,
                        help="comma-separated stage names to run (default: all); 'data' always runs")


def run(args):
    from ..demo.pipeline import run_pipeline

    only = set(args.only.split(",")) if args.only else None
    run_pipeline(args.out, seed=args.seed, only=only)
    return 0
