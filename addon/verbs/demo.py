"""``synergist demo``: the whole pipeline on the embedded demo data.

Writes ``OUT/data/`` (the demo C3D files and ground_truth.json), ``OUT/demo.blend``,
``OUT/report.json`` and the plots. Each pipeline stage is a function ``stage(ctx)`` listed in
STAGES in pipeline order; each adds its own section to ``ctx.report``.
"""

import importlib
import json
import time
from pathlib import Path

HELP = "run the whole pipeline on the embedded demo data and write a .blend and report.json"

# (name, "module:function"), in pipeline order.
STAGES = [
    ("data", "synergist.addon.verbs.demo:stage_data"),
    ("scene", "synergist.addon.verbs.demo:stage_scene"),
    ("extract", "synergist.addon.verbs.extract:demo_stage"),
    ("synergies", "synergist.addon.demo_scene:stage_synergies"),
    ("simulate", "synergist.addon.verbs.simulate:demo_stage_simulate"),
    ("adapt", "synergist.addon.verbs.adapt:demo_stage_adapt"),
    ("optimise", "synergist.addon.verbs.optimise:demo_stage"),
    ("blender_simulate", "synergist.addon.demo_stages:stage_simulate"),
    ("blender_optimise", "synergist.addon.demo_stages:stage_optimise"),
    ("study", "synergist.addon.verbs.study:demo_stage"),
    ("blender_study", "synergist.addon.study_scene:demo_stage"),
    ("plots", "synergist.addon.demo_plots:stage_plots"),
]


class DemoContext:
    def __init__(self, out, seed, quiet=False):
        self.out = Path(out)
        self.seed = int(seed)
        self.report = {"seed": self.seed, "stages": {}}
        self.data = {}
        self.quiet = quiet

    def log(self, msg):
        if not self.quiet:
            print(f"[demo] {msg}", flush=True)


def add_arguments(parser):
    parser.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the demo data (default 0)")
    parser.add_argument("--only", default=None,
                        help="comma-separated stage names to run (default: all); 'data' always runs")


def _resolve(target):
    module_name, func = target.split(":")
    # Resolve relative to this package so the installed extension (bl_ext.*) works too.
    pkg_root = __package__.rsplit(".addon", 1)[0]
    module_name = pkg_root + module_name[len("synergist"):] if module_name.startswith("synergist") else module_name
    return getattr(importlib.import_module(module_name), func)


def run_pipeline(out, seed=0, only=None, quiet=False):
    ctx = DemoContext(out, seed, quiet)
    ctx.out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    for name, target in STAGES:
        if only and name != "data" and name not in only:
            continue
        t0 = time.perf_counter()
        ctx.log(f"{name} ...")
        _resolve(target)(ctx)
        ctx.report["stages"][name] = round(time.perf_counter() - t0, 3)
        ctx.log(f"{name} done in {ctx.report['stages'][name]:.2f} s")
    stage_save(ctx)
    ctx.report["seconds"] = round(time.perf_counter() - t_all, 3)
    (ctx.out / "report.json").write_text(json.dumps(ctx.report, indent=2))
    ctx.log(f"wrote {ctx.out / 'demo.blend'} and {ctx.out / 'report.json'}")
    return ctx


def run(args):
    only = set(args.only.split(",")) if args.only else None
    run_pipeline(args.out, seed=args.seed, only=only)
    return 0


def stage_data(ctx):
    """Generate the demo C3D files and ground truth into OUT/data."""
    from ...analysis import demo_data

    path = demo_data.write_dataset(ctx.out / "data", seed=ctx.seed)
    ctx.data["dataset"] = path.parent
    ctx.data["truth"] = demo_data.load_truth(path)
    t = ctx.data["truth"]
    ctx.report["data"] = {"dir": str(path.parent), "muscles": t["muscles"],
                          "trials": [tr["name"] for tr in t["trials"]],
                          "conditions": sorted({tr["condition"] for tr in t["trials"]})}


def stage_scene(ctx):
    """A fresh scene built through the operators' code (addon/demo_scene.py): markers, the demo
    arm keyed per trial, an arm baked from markers, a BVH round trip, the EMG recordings."""
    from .. import demo_scene

    demo_scene.stage_scene(ctx)


def stage_save(ctx):
    import bpy

    bpy.ops.wm.save_as_mainfile(filepath=str((ctx.out / "demo.blend").resolve()))
