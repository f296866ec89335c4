"""The demo pipeline: every stage on the embedded demo data, in order (``synergist demo``).

Writes ``OUT/data/`` (the demo C3D files and ground_truth.json), ``OUT/demo.blend``,
``OUT/report.json`` and the plots. Each stage is a function ``stage(ctx)`` listed in
:data:`STAGES` in pipeline order; each adds its own section to ``ctx.report``. The bpy-free
stages are in ``demo/core_stages.py``, the ones that build and run the Blender scene in
``demo/scene.py`` and ``demo/blender_stages.py``.
"""

import importlib
import json
import time
from pathlib import Path

# (name, "module:function" relative to this package), in pipeline order.
STAGES = [
    ("data", "pipeline:stage_data"),
    ("scene", "scene:stage_scene"),
    ("extract", "core_stages:stage_extract"),
    ("synergies", "scene:stage_synergies"),
    ("simulate", "core_stages:stage_simulate"),
    ("adapt", "core_stages:stage_adapt"),
    ("optimise", "core_stages:stage_optimise"),
    ("blender_simulate", "blender_stages:stage_simulate"),
    ("blender_optimise", "blender_stages:stage_optimise"),
    ("study", "core_stages:stage_study"),
    ("blender_study", "blender_stages:stage_study"),
    ("plots", "plots:stage_plots"),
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


def _resolve(target):
    module_name, func = target.split(":")
    # Relative to this package so the installed extension (bl_ext.*.synergist.demo) works too.
    return getattr(importlib.import_module(f".{module_name}", __package__), func)


def run_pipeline(out, seed=0, only=None, quiet=False):
    """Run the stages (``only``: a set of stage names; "data" always runs); returns the context."""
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


def stage_data(ctx):
    """Generate the demo C3D files and ground truth into OUT/data."""
    from . import data as demo_data

    path = demo_data.write_dataset(ctx.out / "data", seed=ctx.seed)
    ctx.data["dataset"] = path.parent
    ctx.data["truth"] = demo_data.load_truth(path)
    t = ctx.data["truth"]
    ctx.report["data"] = {"dir": str(path.parent), "muscles": t["muscles"],
                          "trials": [tr["name"] for tr in t["trials"]],
                          "conditions": sorted({tr["condition"] for tr in t["trials"]})}


def stage_save(ctx):
    import bpy

    bpy.ops.wm.save_as_mainfile(filepath=str((ctx.out / "demo.blend").resolve()))
