"""``synergist batch`` on dask.distributed over the shared pitches and the shared upper-limb trial
(issue 21): one folder per trial with the single verbs' files and the same synergies (bit for bit
with the same BLAS thread count), a worker killed mid-batch, --resume doing no work, an external
scheduler on 127.0.0.1, and ``study`` over a batch. Reads ../shared/data (never copied into the
repository; copies for the study go to pytest's tmp folder)."""

import json
import re
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
PITCHES = sorted((DATA / "real-throws").glob("*.c3d"))
UPPER = DATA / "real" / "markers_analogs.c3d"
INPUTS = PITCHES + [UPPER]
# the verb's own options for a short run: 2 NMF restarts, no adaptation of the arm
MS_OPTS = ["--restarts", "2", "--no-adapt"]
STEPS = "angles; motion-synergies " + " ".join(MS_OPTS)
ANGLES_FILES = {"angles.csv", "angles.json", "angles.mot", "angles.png"}
MS_FILES = {"synergies.json", "activations.csv", "residuals.csv", "arm.json", "report.json"}
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

pytestmark = pytest.mark.skipif(len(PITCHES) < 2 or not UPPER.exists(), reason="shared data missing")


def _cli(*argv, env=None, timeout=600):
    e = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "synergist", *map(str, argv)], capture_output=True, text=True,
                          env=e, timeout=timeout)


def _trial_name(p):
    return Path(p).stem


@pytest.fixture(scope="module")
def killed_batch(tmp_path_factory):
    """The 3 trials through angles + motion-synergies on a LocalCluster of 2 workers; one worker
    process is SIGKILLed while it runs a trial. Returns (out dir, the killed task's key, summary)."""
    from synergist.cli import batch_run as batch

    out = tmp_path_factory.mktemp("batch") / "out"
    killed = {}

    def killer(client):
        def watch():
            t0 = time.time()
            while time.time() - t0 < 300 and "pid" not in killed:
                busy = {w: ks for w, ks in client.processing().items() if ks}
                if len(busy) >= 1 and time.time() - t0 > 8:  # a trial well under way
                    w, keys = next(iter(busy.items()))
                    pid = client.run(os.getpid, workers=[w])[w]
                    killed.update(pid=pid, key=list(keys)[0], worker=w)
                    os.kill(pid, signal.SIGKILL)
                    return
                time.sleep(0.5)

        threading.Thread(target=watch, daemon=True).start()

    lines = []
    t0 = time.perf_counter()
    summary = batch.run_batch([str(p) for p in INPUTS], STEPS, out, seed=0, workers=2, say=lines.append,
                              progress=lambda c: lines.append(c["line"]), on_client=killer)
    summary["seconds"] = time.perf_counter() - t0
    summary["lines"] = lines
    return out, killed, summary


@pytest.fixture(scope="module")
def single_verbs(tmp_path_factory):
    """Each trial through the verbs alone (in parallel subprocesses), BLAS on one thread as in a
    batch worker (the keyframe refinement amplifies 1e-13 differences of a multi-threaded BLAS's
    summation order)."""
    root = tmp_path_factory.mktemp("single")
    procs = []
    for p in INPUTS:
        d = root / _trial_name(p)
        cmd = f"{sys.executable} -m synergist angles {p} --out {d} && " \
              f"{sys.executable} -m synergist motion-synergies {p} {' '.join(MS_OPTS)} --seed 0 --out {d}"
        procs.append(subprocess.Popen(cmd, shell=True, env=dict(os.environ, **ONE_THREAD),
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
    for pr in procs:
        _, err = pr.communicate(timeout=900)
        assert pr.returncode == 0, err[-500:]
    return root


def test_batch_matches_the_single_verbs(killed_batch, single_verbs):
    out, _, summary = killed_batch
    assert summary["done"] == 3 and summary["failed"] == 0 and not summary["cancelled"], summary["lines"]
    index = json.loads((out / "batch.json").read_text())
    assert index["complete"] and index["counts"]["done"] == 3
    assert index["settings"]["seed"] == 0
    assert [t["name"] for t in index["trials"]] == [_trial_name(p) for p in INPUTS]
    for rec, p in zip(index["trials"], INPUTS):
        folder = out / rec["name"]
        alone = single_verbs / rec["name"]
        assert rec["status"] == "done" and rec["error"] is None
        assert rec["seed"] == 0 and rec["wall_s"] > 0 and rec["worker"].startswith("tcp://127.0.0.1:")
        assert rec["inputs"][0]["sha256"] == __import__("hashlib").sha256(p.read_bytes()).hexdigest()
        assert [s[0] for s in rec["steps"]] == ["angles", "motion-synergies"]
        # one Dask task per trial and step, each on a worker of the cluster
        assert [t["verb"] for t in rec["tasks"]] == ["angles", "motion-synergies"]
        assert all(t["worker"].startswith("tcp://127.0.0.1:") and t["wall_s"] > 0 for t in rec["tasks"])
        # exactly the single verbs' files
        assert {f.name for f in folder.iterdir()} == {f.name for f in alone.iterdir()} == ANGLES_FILES | MS_FILES
        assert set(rec["files"]) == ANGLES_FILES | MS_FILES
        a = json.loads((folder / "synergies.json").read_text())
        b = json.loads((alone / "synergies.json").read_text())
        assert a["n_synergies"] == b["n_synergies"] and a["seed"] == b["seed"] == 0
        np.testing.assert_allclose(a["W"], b["W"], rtol=0, atol=1e-12)
        for ta, tb in zip(a["trials"], b["trials"]):
            np.testing.assert_allclose(ta["C"], tb["C"], rtol=0, atol=1e-12)
        assert (folder / "angles.csv").read_bytes() == (alone / "angles.csv").read_bytes()


def test_a_killed_worker_loses_nothing_and_resume_does_no_work(killed_batch):
    out, killed, summary = killed_batch
    assert "pid" in killed, "no worker was killed"
    # the worker died in one step's task (one task per trial and step): that step ran again
    assert re.search(r"-[12]-(angles|motion-synergies)$", killed["key"]), killed["key"]
    index = json.loads((out / "batch.json").read_text())
    names = [t["name"] for t in index["trials"]]
    assert len(names) == len(set(names)) == 3 and all(t["status"] == "done" for t in index["trials"])
    assert not (out / ".partial").exists()  # no partial trial folders left
    assert sorted(p.name for p in out.iterdir()) == sorted(names + ["batch.json"])
    for rec in index["trials"]:
        assert {f.name for f in (out / rec["name"]).iterdir()} == ANGLES_FILES | MS_FILES
    mtimes = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != "batch.json"}
    t0 = time.perf_counter()
    res = _cli("batch", *INPUTS, "--steps", STEPS, "--workers", "2", "--out", out, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "3 trials, 0 to run, 3 already done" in res.stdout
    assert time.perf_counter() - t0 < 60
    again = json.loads((out / "batch.json").read_text())
    assert [t["status"] for t in again["trials"]] == ["skipped"] * 3 and again["complete"]
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes  # nothing rewritten


def test_a_failed_trial_does_not_stop_the_others(tmp_path):
    bad = tmp_path / "broken.c3d"
    bad.write_bytes(b"not a c3d file")
    res = _cli("batch", PITCHES[0], bad, "--steps", "angles", "--workers", "1", "--backend", "local",
               "--out", tmp_path / "out", timeout=300)
    assert res.returncode == 1
    assert res.stderr.strip().splitlines()[-1].startswith("synergist batch: error: 1 of 2 trials failed")
    index = json.loads((tmp_path / "out" / "batch.json").read_text())
    status = {t["name"]: t for t in index["trials"]}
    assert status[PITCHES[0].stem]["status"] == "done"
    assert status["broken"]["status"] == "failed" and "\n" not in status["broken"]["error"]
    assert status["broken"]["error"].startswith("angles: ")
    assert not (tmp_path / "out" / "broken").exists()


def test_ctrl_c_keeps_finished_trials_and_says_how_many_remain(tmp_path):
    inputs = []
    for i in range(6):
        f = tmp_path / "in" / f"p{i}.c3d"
        f.parent.mkdir(exist_ok=True)
        shutil.copyfile(PITCHES[i % 2], f)
        inputs.append(f)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "synergist", "batch", *map(str, inputs), "--steps", "angles",
                             "--workers", "1", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.time()
        for line in proc.stderr:
            if line.startswith("batch: 1 done"):
                proc.send_signal(signal.SIGINT)
                break
            assert time.time() - t0 < 180
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("synergist batch: cancelled: ") and "remain" in last
    index = json.loads((out / "batch.json").read_text())
    done = [t for t in index["trials"] if t["status"] == "done"]
    rest = [t for t in index["trials"] if t["status"] == "not run"]
    assert done and rest and len(done) + len(rest) == 6 and not index["complete"]
    assert f"{len(rest)} remain" in last
    for t in done:
        assert {f.name for f in (out / t["name"]).iterdir()} == ANGLES_FILES
    assert not (out / ".partial").exists()
    res = _cli("batch", *inputs, "--steps", "angles", "--workers", "1", "--out", out, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"6 trials, {6 - len(done)} to run, {len(done)} already done" in res.stdout


def test_bad_steps_are_one_line_errors(tmp_path):
    for steps, words in (("angle", "not a batch step"), ("angles --nope 1", "--nope"),
                         ("angles --out X", "leave --out out")):
        res = _cli("batch", PITCHES[0], "--steps", steps, "--out", tmp_path, timeout=60)
        assert res.returncode == 1 and len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert words in res.stderr


def test_an_external_scheduler_on_localhost(tmp_path):
    sched_file = tmp_path / "scheduler.json"
    env = dict(os.environ, **ONE_THREAD)
    procs = []
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                                       "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        t0 = time.time()
        while not sched_file.exists() and time.time() - t0 < 60:
            time.sleep(0.2)
        assert sched_file.exists(), "the scheduler did not start in 60 s"
        time.sleep(0.5)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--host", "127.0.0.1",
                                       "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        res = _cli("batch", *INPUTS, "--steps", "angles", "--scheduler", address, "--out", tmp_path / "out",
                   timeout=240)
        assert res.returncode == 0, res.stderr
        assert f"scheduler {address}" in res.stdout and "dashboard" in res.stdout
        index = json.loads((tmp_path / "out" / "batch.json").read_text())
        assert index["complete"] and index["counts"]["done"] == 3
        assert all(t["worker"].startswith("tcp://127.0.0.1:") for t in index["trials"])
        for t in index["trials"]:
            assert {f.name for f in (tmp_path / "out" / t["name"]).iterdir()} == ANGLES_FILES
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)


def test_study_over_a_batch(tmp_path):
    """The demo study's C3D files (3 subjects x 3 conditions x 2 trials, raw EMG and a hand marker)
    through ``extract`` as a batch over its manifest, then ``study batch.json``: study.json and
    its figures, on the batch's synergies."""
    from synergist.demo import study as demo_study

    st, _ = demo_study.make_study(n_subjects=3, trials_per_condition=2, seed=0)
    manifest = demo_study.write_files(tmp_path / "data", st, fmt="csv")
    res = _cli("batch", manifest, "--steps", "extract --restarts 2", "--workers", "2", "--out", tmp_path / "b",
               timeout=400)
    assert res.returncode == 0, res.stderr
    index = json.loads((tmp_path / "b" / "batch.json").read_text())
    n = sum(len(s.trials) for s in st.subjects)
    assert index["counts"]["done"] == n
    assert {t["subject"] for t in index["trials"]} == {s.name for s in st.subjects}
    for t in index["trials"]:
        assert {f.name for f in (tmp_path / "b" / t["name"]).iterdir()} == {"synergies.json"}
    res = _cli("study", tmp_path / "b" / "batch.json", "--restarts", "2", "--workers", "1", "--out",
               tmp_path / "s", timeout=400)
    assert res.returncode == 0, res.stderr
    study = json.loads((tmp_path / "s" / "study.json").read_text())
    assert study["source"].endswith("batch.json") and len(study["subjects"]) == 3
    assert study["conditions"] == st.conditions
    assert study["figures"] and all((tmp_path / "s" / f).is_file() for f in study["figures"].values())
    # release speed against the c_i features over the batch's trials (printed, and in study.json)
    rv = study["release_speed_vs_coefficients"]
    assert rv["n_trials"] == n and len(rv["synergies"]) == study["n"]
    assert res.stdout.count("release speed vs c") == study["n"] and f"over {n} trials" in res.stdout
