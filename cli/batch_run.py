"""``synergist batch``'s engine: a whole dataset through a chain of verbs on Dask (bpy-free).

It lives in ``cli`` because it runs the verbs themselves (``batch_steps``: each step is the verb's
own parser and ``run``); Blender's *Run Batch* reaches it through ``addon/seams.py``, which the
package root's ``register()`` fills, so the Blender layer never imports ``cli``.

:func:`run_batch` collects the trials (files, folders searched recursively by extension, or a
study manifest), skips those whose complete result is already in ``DIR/batch.json`` with the
same key (inputs' SHA-256, steps, seed: ``batch_index.trial_key``), and submits one task per
trial and step (``batch_steps.run_step``, each after the trial's previous step) to a ``dask.distributed`` cluster: a
``LocalCluster`` of worker processes (one thread each, on 127.0.0.1) by default, or an
existing scheduler (``tcp://HOST:PORT`` or a scheduler file) that dask-jobqueue (SLURM, PBS) or
dask-kubernetes started; the workers must see DIR and the inputs at the same paths (a shared
file system). Without ``distributed`` installed (e.g. inside Blender) the trials run (one task each) on a
local process pool (threads, one at a time, inside a Blender binary).

Nothing lost, nothing twice: a trial is written under ``DIR/.partial`` and renamed when complete;
a worker that dies has its task rerun by the scheduler (up to
``distributed.scheduler.allowed-failures`` times, then the trial is ``failed``); batch.json is
rewritten (temporary name, rename) after every finished trial, so an interrupted batch keeps
every finished trial and the next run resumes the rest.
"""

import concurrent.futures as cf
import importlib.util
import logging
import os
import shutil
import sys
import time
from pathlib import Path

from ..errors import SynergistError
from ..workflows import batch_index as BI
from . import batch_steps as BS

ENABLE_DASK = ("pip install dask==2026.11.0 distributed==2026.11.0 (requirements.txt pins them; "
               "inside Blender: run `python -m synergist batch` from the project's venv instead)")
# LocalCluster workers: no statistical profiler (its 10 ms stack sampling costs a task GIL time), no GIL
# monitor, and glibc's own malloc trimming (Dask's MALLOC_TRIM_THRESHOLD_=64 KiB returns numpy's
# temporaries to the OS at once and costs CPU in page faults); BLAS on one thread.
WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.system-monitor.gil.enabled": False,
                 "distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                                                         "OPENBLAS_NUM_THREADS": 1}}
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              BS.ROLLOUT_THREADS_ENV: "1"}


def have_dask():
    """Whether ``dask.distributed`` can be imported here."""
    return importlib.util.find_spec("distributed") is not None and importlib.util.find_spec("dask") is not None


def _is_manifest(path):
    p = Path(path)
    if p.suffix.lower() == ".toml":
        return True
    if p.suffix.lower() != ".csv":
        return False
    try:
        with open(p, encoding="utf-8-sig", errors="replace") as f:
            for line in f:
                if line.strip() and not line.lstrip().startswith("#"):
                    head = [h.strip() for h in line.split(",")]
                    return "file" in head and "subject" in head
    except OSError:
        return False
    return False


def collect_inputs(inputs, extensions=(".c3d",), exclude=None):
    """INPUT... -> [{"path", "subject", "condition", ...}]: a file as itself, a folder by its
    files with ``extensions`` (recursive, sorted; ``exclude`` a folder left out: the batch's
    own output), a study manifest (.toml, or a .csv with file and subject columns) by its
    trials with their subject, condition, height_m, mass_kg and hand_marker."""
    exts = tuple(e.lower() if e.startswith(".") else "." + e.lower() for e in extensions)
    exclude = Path(exclude).resolve() if exclude else None
    out, seen = [], set()

    def add(item):
        key = str(Path(item["path"]).resolve())
        if key not in seen:
            seen.add(key)
            out.append(item)

    for given in inputs:
        p = Path(given)
        if p.is_dir():
            found = sorted(q for q in p.rglob("*") if q.is_file() and q.suffix.lower() in exts
                           and not (exclude and (exclude == q.resolve().parent or exclude in q.resolve().parents)))
            if not found:
                raise SynergistError(f"{p}: no {'/'.join(exts)} files in this folder")
            for q in found:
                add({"path": str(q)})
        elif p.is_file() and _is_manifest(p):
            from ..analysis import study as ST

            st = ST.read_manifest(str(p))
            for s in st.subjects:
                for t in s.trials:
                    add({"path": str(t.file), "subject": s.name, "condition": t.condition,
                         "trial": t.name, "height_m": s.height_m, "mass_kg": s.mass_kg,
                         "hand_marker": s.hand_marker, "manifest": str(p)})
        elif p.is_file():
            add({"path": str(p)})
        else:
            raise SynergistError(f"{p}: no such file or folder")
    if not out:
        raise SynergistError("batch: no inputs")
    return out


def plan(inputs, steps, out_dir, seed=0, resume=True):
    """The trials of a batch: (specs to run, records of trials skipped as already done, the
    previous index or None). ``steps`` [(verb, opts)] from :func:`batch_steps.parse_steps`."""
    out_dir = Path(out_dir)
    previous = BI.read_index(out_dir / BI.INDEX)
    before = {r.get("name"): r for r in (previous or {}).get("trials", []) if isinstance(r, dict)}
    steps = [(v, BS.with_seed(v, o, seed)) for v, o in steps]
    names = BI.trial_names([i["path"] for i in inputs])
    specs, skipped = [], []
    for item, name in zip(inputs, names):
        digest = BI.sha256_file(item["path"])
        key = BI.trial_key([digest], [[v] + o for v, o in steps], seed)
        record = {k: v for k, v in item.items() if k != "path"}
        record.update(name=name, inputs=[{"path": str(Path(item["path"]).resolve()), "sha256": digest}],
                      steps=[[v] + o for v, o in steps], seed=seed, key=key)
        old = before.get(name)
        if resume and BI.is_complete(out_dir, old, key):
            skipped.append(dict(old, **{k: record[k] for k in ("inputs", "steps", "seed", "key")},
                                status="skipped"))
            continue
        specs.append({"name": name, "input": str(Path(item["path"]).resolve()), "out_dir": str(out_dir.resolve()),
                      "steps": steps, "record": record})
    return specs, skipped, previous


class _Dask:
    """A dask.distributed client: a LocalCluster of processes (127.0.0.1) or an existing scheduler."""

    def __init__(self, scheduler=None, workers=None, memory_limit="auto", say=print):
        import dask
        from distributed import Client, LocalCluster

        self.cluster = None
        self.chains = {}  # a trial's last step -> all of its steps' futures
        if scheduler:
            if os.path.isfile(scheduler):
                self.client = Client(scheduler_file=scheduler, timeout="30s")
            else:
                self.client = Client(scheduler, timeout="30s")
            where = self.client.scheduler.address
            nworkers = len(self.client.nthreads())
            say(f"batch: scheduler {where} ({nworkers} workers now)")
        else:
            n = int(workers or os.cpu_count() or 1)
            dashboard = ":0" if importlib.util.find_spec("bokeh") else None
            with dask.config.set(WORKER_CONFIG):
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                            dashboard_address=dashboard, memory_limit=memory_limit,
                                            env=dict(WORKER_ENV), silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            say(f"batch: LocalCluster of {n} worker processes, 1 thread each, memory limit "
                f"{memory_limit} per worker")
        try:  # import the verbs in every worker now, in parallel, not in each worker's first task
            self.client.run(_warm_up)
        except Exception:  # noqa: BLE001  (a worker that cannot import them fails its tasks with the reason)
            pass
        if importlib.util.find_spec("bokeh") or scheduler:
            say(f"batch: dashboard {self.client.dashboard_link}")
        else:
            say("batch: dashboard off (pip install bokeh>=3.1 to see it)")

    def submit(self, spec):
        """One task per trial and step, each after the trial's previous one; the last one's future
        (its result: the trial's record). A worker lost mid-step has that step rerun (and the steps
        whose results died with it)."""
        base = f"trial-{spec['name']}-{spec['record']['key'][:12]}"
        fut, chain = None, []
        for k, (verb, _) in enumerate(spec["steps"]):
            fut = self.client.submit(BS.run_step, spec, k, fut, key=f"{base}-{k + 1}-{verb}", pure=False)
            chain.append(fut)
        self.chains[fut] = chain
        return fut

    def forget(self, fut):
        """A trial's last step is in: its steps' results can go."""
        self.chains.pop(fut, None)

    def wait(self, pending, timeout):
        from distributed import wait

        try:
            done, _ = wait(list(pending), timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return set()
        except Exception as exc:  # distributed's own timeout class on older versions
            if "Timeout" in type(exc).__name__:
                return set()
            raise
        return set(done)

    def cancel(self, futures):
        try:
            self.client.cancel([f for fut in futures for f in self.chains.get(fut, [fut])], force=True)
        except Exception:  # noqa: BLE001  (a closing cluster: nothing left to cancel)
            pass

    def close(self):
        for thing in (self.client, self.cluster):
            if thing is not None:
                try:
                    thing.close()
                except Exception:  # noqa: BLE001
                    pass


class _Local:
    """The fallback without dask: a process pool (spawned Python interpreters), or one worker
    thread inside a Blender binary (a Blender executable cannot be spawned as a pool worker)."""

    def __init__(self, workers=None, say=print):
        in_python = os.path.basename(sys.executable).lower().startswith("python")
        if in_python:
            import multiprocessing

            n = int(workers or os.cpu_count() or 1)
            self.pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                               initializer=_init_worker)
            say(f"batch: local process pool of {n} workers (dask.distributed is not installed: {ENABLE_DASK})")
        else:
            self.pool = cf.ThreadPoolExecutor(max_workers=1)
            say(f"batch: one worker thread (dask.distributed is not installed here: {ENABLE_DASK})")

    def submit(self, spec):
        return self.pool.submit(BS.run_trial, spec)

    def forget(self, fut):
        """Nothing to release: one task per trial."""

    def wait(self, pending, timeout):
        done, _ = cf.wait(list(pending), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return set(done)

    def cancel(self, futures):
        for f in futures:
            f.cancel()

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)


def _init_worker():
    os.environ.update(WORKER_ENV)


def _warm_up():
    """Import the batch steps' verbs (and numpy, scipy, mujoco behind them) in a worker."""
    for verb in BS.STEPS:
        BS._parser(verb)
    return True


def _failed_record(spec, exc):
    from .batch_steps import _one_line

    rec = dict(spec["record"], name=spec["name"], status="failed", files=[], wall_s=None, worker=None)
    kind = type(exc).__name__
    rec["error"] = (f"the worker running it died too often ({kind}: {_one_line(exc)})"
                    if kind == "KilledWorker" else f"{kind}: {_one_line(exc)}")
    return rec


def _line(done, failed, skipped, remaining, rate, eta):
    eta_s = "-" if eta is None else (f"{eta:.0f} s" if eta < 120 else f"{eta / 60:.1f} min")
    rate_s = "-" if rate is None else (f"{rate * 60:.2f} trials/min")
    return (f"batch: {done} done, {failed} failed, {skipped} skipped, {remaining} remaining; "
            f"{rate_s}, ETA {eta_s}")


def run_batch(inputs, steps, out_dir, seed=0, resume=True, scheduler=None, workers=None, memory_limit="auto",
              extensions=(".c3d",), backend="auto", say=print, progress=None, cancel=None, on_client=None):
    """Run a batch; returns the summary ``{"done", "failed", "skipped", "remaining", "cancelled",
    "index", "wall_s"}`` (counts of this run; ``index`` the path of batch.json).

    ``steps``: the ``--steps`` text or [(verb, opts)]; ``backend`` "dask", "local" or "auto"
    (dask when installed); ``say(line)`` for messages; ``progress(counts)`` after each finished
    trial with ``counts`` {done, failed, skipped, remaining, total, rate_per_s, eta_s, line};
    ``cancel()`` polled twice a second: True stops the batch as Ctrl-C does (finished trials
    kept, the rest ``not run`` in batch.json); ``on_client(client)`` is called with the
    ``distributed.Client`` once the cluster is up (tests and tools: e.g. to watch the workers)."""
    t_start = time.perf_counter()
    if isinstance(steps, str):
        steps = BS.parse_steps(steps)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    items = collect_inputs(inputs, extensions, exclude=out_dir)
    specs, skipped, previous = plan(items, steps, out_dir, seed, resume)
    if backend == "auto":
        backend = "dask" if have_dask() else "local"
    if backend == "dask" and not have_dask():
        raise SynergistError(f"batch: dask.distributed is not installed: {ENABLE_DASK}")
    settings = {"steps": [[v] + BS.with_seed(v, o, seed) for v, o in steps], "seed": seed, "resume": resume,
                "backend": backend, "scheduler": scheduler, "workers": workers, "memory_limit": memory_limit,
                "inputs": [str(i) for i in inputs], "extensions": list(extensions), "versions": _versions()}
    records = {r["name"]: r for r in skipped}
    order = BI.trial_names([i["path"] for i in items])
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())

    def write_index(final=False):
        trials = [records[n] for n in order if n in records]
        BI.write_json_atomic(out_dir / BI.INDEX, {
            "format": BI.FORMAT, "version": BI.VERSION, "settings": settings, "started": started,
            "wall_s": round(time.perf_counter() - t_start, 3), "complete": final and all(
                r["status"] in ("done", "skipped") for r in trials) and len(trials) == len(order),
            "counts": {s: sum(r["status"] == s for r in trials) for s in ("done", "failed", "skipped", "not run")},
            "trials": trials})

    counts = {"done": 0, "failed": 0, "skipped": len(skipped), "remaining": len(specs), "total": len(order)}
    say(f"batch: {len(order)} trials, {len(specs)} to run, {len(skipped)} already done (skipped); "
        f"steps: {'; '.join(' '.join([v] + o) for v, o in steps)}")
    write_index()
    cancelled = False
    if specs:
        runner = _Dask(scheduler, workers, memory_limit, say) if backend == "dask" else _Local(workers, say)
        if on_client is not None and backend == "dask":
            on_client(runner.client)
        pending = {}
        t_run = time.perf_counter()
        try:
            pending = {runner.submit(s): s for s in specs}
            while pending:
                if cancel is not None and cancel():
                    raise KeyboardInterrupt
                for fut in runner.wait(pending, 0.5):
                    spec = pending.pop(fut)
                    runner.forget(fut)
                    try:
                        rec = fut.result()
                    except Exception as exc:  # noqa: BLE001  (a task the cluster gave up on)
                        rec = _failed_record(spec, exc)
                    records[spec["name"]] = rec
                    counts["done" if rec["status"] == "done" else "failed"] += 1
                    counts["remaining"] = len(pending)
                    finished = counts["done"] + counts["failed"]
                    rate = finished / max(time.perf_counter() - t_run, 1e-9)
                    eta = counts["remaining"] / rate if rate > 0 else None
                    line = _line(counts["done"], counts["failed"], counts["skipped"], counts["remaining"], rate, eta)
                    if rec["status"] == "failed":
                        say(f"batch: {spec['name']} failed: {rec['error']}")
                    write_index()
                    if progress is not None:
                        progress(dict(counts, rate_per_s=rate, eta_s=eta, line=line))
        except KeyboardInterrupt:
            cancelled = True
            runner.cancel(pending)
            for spec in pending.values():
                records.setdefault(spec["name"], dict(spec["record"], name=spec["name"], status="not run",
                                                      files=[], error=None))
            counts["remaining"] = len(pending)
        finally:
            runner.close()
    if not cancelled or not scheduler:  # (an external cluster may still be finishing a cancelled task)
        shutil.rmtree(out_dir / BI.PARTIAL, ignore_errors=True)
    write_index(final=True)
    wall = time.perf_counter() - t_start
    return dict(counts, cancelled=cancelled, index=str(out_dir / BI.INDEX), wall_s=wall)


def _versions():
    from .. import __version__

    out = {"synergist": __version__}
    for mod in ("dask", "distributed", "mujoco", "numpy"):
        try:
            out[mod] = __import__(mod).__version__
        except ImportError:
            pass
    return out
