"""Benchmark: the same 8-trial batch (the shared pitches and upper-limb trial, copied in turn into a
temporary folder) through ``angles; motion-synergies --restarts 2 --no-adapt`` on 1 and 2
LocalCluster workers, against calling the same trial task in-process one after another.

Prints, as medians over ``--repeats``: the in-process time per trial, the batch's wall time on 1
and 2 workers (with and without the cluster's start-up), the parallel efficiency
T1 / (2 T2) (target >= 0.8 on 2 cores) and the scheduler's overhead per task,
(T1 - T_in-process) / 8 against the in-process time per trial (target <= 5 %). The load average
is printed too: on a shared machine other jobs take cores. Run:
``.venv/bin/python bench/batch.py [--repeats 1] [--trials 8] [--steps "..."]``.
"""

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
STEPS = "angles; motion-synergies --restarts 2 --no-adapt"


def _inputs(tmp, n):
    files = sorted((DATA / "real-throws").glob("*.c3d")) + [DATA / "real" / "markers_analogs.c3d"]
    out = []
    for i in range(n):
        src = files[i % len(files)]
        dst = Path(tmp) / "in" / f"t{i + 1}_{src.name}"
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
        out.append(str(dst))
    return out


def _in_process(inputs, steps, out):
    from synergist.cli import batch_run as batch, batch_steps

    specs, _, _ = batch.plan(batch.collect_inputs(inputs), batch_steps.parse_steps(steps), out, seed=0,
                             resume=False)
    times, cpu = [], []
    for spec in specs:
        t0 = time.perf_counter()
        rec = batch_steps.run_trial(spec)
        times.append(time.perf_counter() - t0)
        cpu.append(rec["cpu_s"])
        assert rec["status"] == "done", rec["error"]
    return times, cpu


def _batch(inputs, steps, out, workers):
    from synergist.cli import batch_run as batch

    ready = {}
    t0 = time.perf_counter()
    s = batch.run_batch(inputs, steps, out, seed=0, resume=False, workers=workers, backend="dask",
                        say=lambda m: None, on_client=lambda c: ready.setdefault("t", time.perf_counter()))
    t1 = time.perf_counter()
    assert s["done"] == len(inputs), s
    import json

    cpu = [t["cpu_s"] for t in json.loads((Path(out) / "batch.json").read_text())["trials"]]
    return t1 - t0, t1 - ready["t"], sum(cpu)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--steps", default=STEPS)
    args = parser.parse_args()
    print(f"cpus {os.cpu_count()}  python {sys.version.split()[0]}  load average {os.getloadavg()[0]:.1f}  "
          f"steps: {args.steps}", flush=True)
    rows = {"inproc": [], "w1": [], "w1_run": [], "w2": [], "w2_run": [], "cpu_in": [], "cpu_w1": [], "cpu_w2": []}
    with tempfile.TemporaryDirectory() as tmp:
        inputs = _inputs(tmp, args.trials)
        for r in range(args.repeats):
            per, cpu = _in_process(inputs, args.steps, Path(tmp) / f"inproc{r}")
            rows["inproc"].append(sum(per))
            rows["cpu_in"].append(sum(cpu))
            print(f"in-process  {sum(per):7.1f} s  ({statistics.median(per):.1f} s per trial median)", flush=True)
            for w in (1, 2):
                wall, run, cpu_w = _batch(inputs, args.steps, Path(tmp) / f"w{w}_{r}", w)
                rows[f"w{w}"].append(wall)
                rows[f"w{w}_run"].append(run)
                rows[f"cpu_w{w}"].append(cpu_w)
                print(f"{w} worker(s)  {wall:7.1f} s  ({run:.1f} s after the cluster was up)  "
                      f"load average {os.getloadavg()[0]:.1f}", flush=True)
    m = {k: statistics.median(v) for k, v in rows.items()}
    n = args.trials
    eff = m["w1_run"] / (2 * m["w2_run"])
    eff_wall = m["w1"] / (2 * m["w2"])
    overhead = (m["w1_run"] - m["inproc"]) / n
    print(f"medians: in-process {m['inproc']:.1f} s, 1 worker {m['w1']:.1f} s ({m['w1_run']:.1f} s running), "
          f"2 workers {m['w2']:.1f} s ({m['w2_run']:.1f} s running)")
    print(f"speed-up 2 vs 1 worker {m['w1_run'] / m['w2_run']:.2f}x; parallel efficiency {eff:.2f} "
          f"({eff_wall:.2f} with the cluster start-up) (target >= 0.8)")
    print(f"scheduler overhead per task {overhead:+.2f} s = {100 * overhead / (m['inproc'] / n):+.1f} % "
          f"of a {m['inproc'] / n:.1f} s trial in-process (target <= 5 %)")
    # CPU seconds do not depend on what else the machine runs: the worker process's CPU over its
    # tasks (task, event loop, heartbeats) against the same tasks in this process
    for w in (1, 2):
        extra = (m[f"cpu_w{w}"] - m["cpu_in"]) / n
        print(f"CPU per task on {w} worker(s) {m[f'cpu_w{w}'] / n:.2f} s vs in-process {m['cpu_in'] / n:.2f} s: "
              f"overhead {extra:+.2f} s = {100 * extra / (m['cpu_in'] / n):+.1f} %")


if __name__ == "__main__":
    main()
