"""``synergist batch INPUT... --steps STEPS --out DIR``: a whole dataset through a chain of verbs.

INPUT: files, folders (searched recursively for ``--ext``) or a study manifest. STEPS: verbs
with their own options, ``"angles; motion-synergies --model myoarm"``. One folder per trial
under DIR with exactly the files the verbs alone write, and DIR/batch.json (status, inputs with
SHA-256, settings, seed, wall time, worker per trial). On ``dask.distributed``: a LocalCluster
of worker processes by default, ``--scheduler`` for an existing cluster. The work is
``cli.batch_run`` (the engine; ``cli.batch_steps`` runs each step with the verb's own parser). Exit 0 when every trial is done or skipped, 1 when one failed (the others
still ran), 130 on Ctrl-C (finished trials kept; the next run resumes).
"""

import sys

from ..errors import SynergistError

HELP = "run a dataset (files, folders, a study manifest) through a chain of verbs on Dask, resumable"


def add_arguments(parser):
    parser.add_argument("inputs", nargs="+", metavar="INPUT",
                        help="files, folders (recursive, by --ext) or a study manifest (.toml / .csv)")
    parser.add_argument("--steps", required=True,
                        help="verbs with their options, separated by ';' (or ',' without options): "
                             "angles, extract, motion-synergies, simulate, optimise, direct; "
                             "e.g. \"angles; motion-synergies --restarts 5\"")
    parser.add_argument("--out", required=True, help="output folder: one folder per trial and batch.json")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed given to every step with a --seed option that does not set one (default 0)")
    parser.add_argument("--resume", action="store_true", default=True,
                        help="skip trials whose inputs and settings match a complete result (default)")
    parser.add_argument("--no-resume", dest="resume", action="store_false", help="rerun every trial")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="an existing Dask scheduler: tcp://HOST:PORT or a scheduler file "
                             "(default: a LocalCluster of processes on this machine)")
    parser.add_argument("--workers", type=int, default=None,
                        help="LocalCluster worker processes, 1 thread each (default: the CPU count)")
    parser.add_argument("--memory-limit", default="auto",
                        help="memory limit per LocalCluster worker, e.g. 4GiB (default auto: the "
                             "machine's memory shared between the workers)")
    parser.add_argument("--ext", default="c3d", help="file extensions searched in folders (default c3d; e.g. c3d,csv)")
    parser.add_argument("--backend", default="auto", choices=["auto", "dask", "local"],
                        help="auto: dask.distributed when installed, else a local process pool")


def run(args):
    from . import batch_run as batch

    if args.workers is not None and args.workers < 1:
        raise SynergistError(f"--workers ({args.workers}) must be >= 1")
    if args.scheduler and args.backend == "local":
        raise SynergistError("--scheduler needs --backend dask (or auto)")
    if args.backend == "auto" and not batch.have_dask():
        print(f"synergist batch: dask.distributed is not installed here; using the local process pool "
              f"({batch.ENABLE_DASK})", file=sys.stderr)
    tty = sys.stderr.isatty()

    def progress(c):
        if tty:
            print("\r" + c["line"] + " " * 4, end="", file=sys.stderr, flush=True)
        else:
            print(c["line"], file=sys.stderr, flush=True)

    summary = batch.run_batch(args.inputs, args.steps, args.out, seed=args.seed, resume=args.resume,
                              scheduler=args.scheduler, workers=args.workers, memory_limit=args.memory_limit,
                              extensions=tuple(e.strip() for e in args.ext.split(",") if e.strip()),
                              backend=args.backend, say=lambda m: print(m, flush=True), progress=progress)
    if tty:
        print(file=sys.stderr)
    if summary["cancelled"]:
        print(f"synergist batch: cancelled: {summary['done']} trials finished and kept, {summary['remaining']} "
              f"remain (run the same command again to resume); {summary['index']}", file=sys.stderr)
        return 130
    print(f"batch: {summary['done']} done, {summary['failed']} failed, {summary['skipped']} skipped "
          f"in {summary['wall_s']:.1f} s; wrote {summary['index']}")
    if summary["failed"]:
        print(f"synergist batch: error: {summary['failed']} of {summary['total']} trials failed "
              f"(their errors are in {summary['index']})", file=sys.stderr)
        return 1
    return 0
