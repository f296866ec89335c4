"""Benchmark: a 10 subjects x 30 trials study (6 and 16 muscles) through ``study.analyse``.

Prints the median wall time of a few runs per configuration: 1 worker (the sequential peer)
against 2 workers (threads and forked processes), the ratio, and CPU seconds per wall second
(about 2 when both cores are busy; OpenBLAS threads count too). Target (issue 7): under 30 s
on a 2-core machine. Run: ``.venv/bin/python bench/study.py [--repeats 3] [--muscles 6,16]``.
"""

import argparse
import os
import statistics
import sys
import time


def _cpu_s():
    """CPU seconds of this process (all threads) and of its finished child processes."""
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--subjects", type=int, default=10)
    parser.add_argument("--trials", type=int, default=30, help="trials per subject (3 conditions)")
    parser.add_argument("--muscles", default="6,16")
    parser.add_argument("--configs", default="thread:1,thread:2,process:2")
    args = parser.parse_args()
    from synergist.demo import study as demo_study
    from synergist.analysis import study

    print(f"cpus {os.cpu_count()}  python {sys.version.split()[0]}", flush=True)
    for d in (int(x) for x in args.muscles.split(",")):
        st, _ = demo_study.make_study(n_subjects=args.subjects, trials_per_condition=args.trials // 3,
                                      n_muscles=d, seed=0)
        medians = {}
        for cfg in args.configs.split(","):
            executor, workers = cfg.split(":")
            times, cores = [], []
            for _ in range(args.repeats):
                c0 = _cpu_s()
                t0 = time.perf_counter()
                res = study.analyse(st, seed=0, workers=int(workers), executor=executor, progress=None)
                times.append(time.perf_counter() - t0)
                cores.append((_cpu_s() - c0) / times[-1])  # CPU seconds per wall second
            medians[cfg] = statistics.median(times)
            print(f"muscles {d:2d}  {cfg:10s} median {medians[cfg]:6.2f} s  (runs {', '.join(f'{t:.2f}' for t in times)})"
                  f"  cpu/wall {statistics.median(cores):.2f}  best_k {res['clustering']['best_k']}", flush=True)
        base = medians.get("thread:1")
        if base:
            for cfg, m in medians.items():
                print(f"muscles {d:2d}  {cfg:10s} speed-up vs thread:1 = {base / m:.2f}x", flush=True)


if __name__ == "__main__":
    main()
