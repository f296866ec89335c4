"""`python -m synergist demo --out DIR` end to end: every stage's section in report.json, the
plots, and a .blend that holds the scene (opened in real Blender)."""

import json
import subprocess
import sys
from pathlib import Path

import bpy
import pytest

DOFS = ("shoulder", "elbow", "wrist")


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo_cli") / "out"
    proc = subprocess.run([sys.executable, "-m", "synergist", "demo", "--out", str(out)],
                          capture_output=True, text=True, timeout=900, cwd=tmp_path_factory.getbasetemp())
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out


def test_report_has_every_stage(demo_out):
    rep = json.loads((demo_out / "report.json").read_text())
    for stage in ("data", "scene", "extract", "synergies", "simulate", "adapt", "optimise",
                  "blender_simulate", "blender_optimise", "study", "blender_study", "plots"):
        assert stage in rep, stage
        assert stage in rep["stages"], stage
    assert rep["seed"] == 0
    assert rep["extract"]["n_synergies"] == 2
    assert min(rep["extract"]["cosine_to_planted"]) >= 0.98
    assert all(rep["simulate"]["r2"][d] > 0.999 for d in DOFS)
    assert all(rep["adapt"]["r2_after"][d] >= 0.95 for d in DOFS)
    for method in ("keyframes", "stepwise"):
        sec = rep["optimise"][method]
        assert set(sec) >= {"r2_before", "r2_after", "seconds", "xcorr_peak", "xcorr_lag"}
    assert all(rep["optimise"]["keyframes"]["r2_after"][d] >= 0.99 for d in DOFS)
    assert rep["study"]["best_k"] == 2
    assert rep["study"]["silhouette_by_k"]["2"] >= 0.71
    for name in rep["plots"]:
        assert (demo_out / name).stat().st_size > 1000
    assert (demo_out / "arm.xml").exists()


def test_blend_holds_the_pipeline(demo_out):
    rep = json.loads((demo_out / "report.json").read_text())
    bpy.ops.wm.open_mainfile(filepath=str(demo_out / "demo.blend"), load_ui=False)
    assert bpy.data.objects["DemoArm"].type == "ARMATURE"
    ctl = bpy.data.objects[rep["blender_simulate"]["controls"]]
    assert "synergy_1" in ctl and "synergy_2" in ctl
    assert rep["blender_simulate"]["sim_action"] in bpy.data.actions
    assert rep["blender_optimise"]["backup_action"] in bpy.data.actions
    assert len([a for a in bpy.data.actions if a.name.endswith(" mocap")]) == 18
    assert "Synergist study.json" in bpy.data.texts
    assert any(img.name.startswith("Synergist study ") for img in bpy.data.images)


def test_every_demo_figure_is_written_by_matplotlib(demo_out):
    """Every PNG the demo writes (its plots and the study's figures) carries matplotlib's
    ``Software`` text chunk: no figure comes from a hand-written encoder."""
    from synergist.analysis import plots

    rep = json.loads((demo_out / "report.json").read_text())
    pngs = sorted(demo_out.rglob("*.png"))
    written = {p.relative_to(demo_out).as_posix() for p in pngs}
    assert set(rep["plots"]) <= written
    assert len(pngs) >= len(rep["plots"]) + 8, written  # the study writes its figures too
    for p in pngs:
        assert plots.png_text(p).get("Software", "").startswith("Matplotlib"), p
