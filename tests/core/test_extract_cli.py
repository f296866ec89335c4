"""The extract verb and its demo stage on the demo C3D files (cli/extract.py, workflows/extract_files.py)."""

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from synergist import cli
from synergist.demo import core_stages
from synergist.demo import data as demo_data

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    # Joint angles are not needed here: skip the simulation that makes them.
    path = demo_data.write_dataset(out, seed=0, angles_fn=lambda W, C, rate_hz: np.zeros((C.shape[1], 3)))
    return demo_data.load_truth(path)


def files(truth):
    return [str(Path(truth["dir"]) / t["file"]) for t in truth["trials"]]


def test_verb_recovers_planted_synergies(dataset, tmp_path, capsys):
    rc = cli.main(["extract", *files(dataset), "--muscles", ",".join(demo_data.MUSCLES),
                   "--normalise", "none", "--out", str(tmp_path)])
    assert rc == 0, capsys.readouterr().err
    out = json.loads((tmp_path / "synergies.json").read_text())
    for key in ("muscles", "n_synergies", "W", "r2", "vaf", "rule", "settings", "trials", "seconds", "seed"):
        assert key in out
    assert out["n_synergies"] == 2 and out["rule"] == "slope" and out["seed"] == 0
    assert out["muscles"] == demo_data.MUSCLES and len(out["r2"]) == 6
    # Without amplitude normalisation the planted W is directly comparable (common EMG gain).
    cos, _ = core_stages.match_planted(dataset["W"], np.array(out["W"]))
    assert cos.min() >= 0.98, cos
    tr = out["trials"][0]
    assert tr["condition"] == "2m" and tr["rate"] == 100.0 and np.shape(tr["C"]) == (2, 200)
    assert out["settings"]["steps"]["bandpass_hz"] == [10.0, 450.0]
    assert out["settings"]["settings"]["normalise"] is None
    # The planted coefficients come back too, up to each synergy's scale.
    C = np.array(tr["C"])
    C_true = dataset["trials"][0]["C"]
    _, idx = core_stages.match_planted(dataset["W"], np.array(out["W"]))
    for i in range(2):
        assert np.corrcoef(C[idx[i]], C_true[i])[0, 1] > 0.95


def test_demo_stage(dataset, tmp_path):
    ctx = SimpleNamespace(out=tmp_path, seed=0, report={}, log=lambda m: None,
                          data={"dataset": Path(dataset["dir"]), "truth": dataset})
    core_stages.stage_extract(ctx)
    rep = ctx.report["extract"]
    assert rep["n_synergies"] == 2 and min(rep["cosine_to_planted"]) >= 0.98
    assert Path(ctx.data["synergies"]).is_file()
    saved = json.loads(Path(ctx.data["synergies"]).read_text())
    assert saved["settings"]["settings"]["normalise"] == "peak"
    assert max(max(max(row) for row in t["C"]) for t in saved["trials"]) > 0


def test_fixed_n_and_rules(dataset, tmp_path, capsys):
    rc = cli.main(["extract", *files(dataset)[:6], "--n", "3", "--restarts", "4",
                   "--time-samples", "50", "--out", str(tmp_path)])
    assert rc == 0, capsys.readouterr().err
    out = json.loads((tmp_path / "synergies.json").read_text())
    assert out["n_synergies"] == 3 and out["rule"] == "fixed" and np.shape(out["trials"][0]["C"]) == (3, 50)
    rc = cli.main(["extract", *files(dataset)[:6], "--rule", "vaf", "--restarts", "4",
                   "--out", str(tmp_path)])
    out = json.loads((tmp_path / "synergies.json").read_text())
    assert rc == 0 and out["rule"] == "vaf" and out["vaf"][out["n_synergies"] - 1] >= 0.9


def test_processed_csv(tmp_path, capsys):
    t = np.arange(300) / 100.0
    W = demo_data.planted_W()
    C = np.stack([np.exp(-0.5 * ((t - 1.0) / 0.2) ** 2), np.exp(-0.5 * ((t - 2.0) / 0.3) ** 2)])
    C[C < 0.05] = 0.0
    A = W @ C
    p = tmp_path / "env_4m.csv"
    lines = ["time," + ",".join(demo_data.MUSCLES)]
    lines += [f"{x:.2f}," + ",".join(f"{v:.6f}" for v in A[:, k]) for k, x in enumerate(t)]
    p.write_text("\n".join(lines) + "\n")
    rc = cli.main(["extract", str(p), "--processed", "--normalise", "none", "--out", str(tmp_path)])
    assert rc == 0, capsys.readouterr().err
    out = json.loads((tmp_path / "synergies.json").read_text())
    assert out["n_synergies"] == 2 and out["trials"][0]["condition"] == "4m"
    assert out["settings"]["steps"]["lowpass_hz"] is None
    # W has no zeros, so an exact W C is not unique (a wider cone also fits): 0.98 as for EMG.
    cos, _ = core_stages.match_planted(W, np.array(out["W"]))
    assert cos.min() > 0.98 and out["r2"][1] > 0.9999


@pytest.mark.parametrize("args, msg", [
    (["nope.c3d"], "nope.c3d: no such file"),
    (["--n", "9"], "n=9: the number of synergies must be 1..6"),
    (["--muscles", "DeltA,Foo"], "no channel for muscle Foo"),
    (["--channels", "DeltA,Bic,XX"], "no channel 'XX'"),
])
def test_errors_are_one_line(dataset, tmp_path, capsys, args, msg):
    argv = ["extract"] + (args if args[0].endswith(".c3d") else files(dataset)[:2] + args)
    rc = cli.main(argv + ["--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and msg in err and err.count("\n") == 1 and "Traceback" not in err


def test_corrupt_input(tmp_path, capsys):
    bad = tmp_path / "bad.c3d"
    bad.write_bytes((DATA / "real" / "markers_analogs.c3d").read_bytes()[:5000])
    rc = cli.main(["extract", str(bad), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and "bad.c3d: corrupt C3D file" in err and err.count("\n") == 1
