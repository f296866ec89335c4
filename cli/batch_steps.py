"""A batch's steps: parsing ``--steps`` and running one trial's chain of verbs (bpy-free).

Each step is the verb itself: its own ``cli/<verb>.py`` parser and ``run(args)``, called in the
worker process, so a trial folder holds exactly the files the verb alone writes. A step's
input and output are filled in per trial (:data:`STEP_IO`): folder verbs (``angles``,
``extract``, ``motion-synergies``) write into the trial folder; file verbs (``simulate``,
``optimise``, ``direct``) write ``<verb>.json`` there (``optimise`` also its trajectories CSV)
and take ``--synergies`` from the trial's ``synergies.json`` when an earlier step wrote one.
A step that has a ``--seed`` option gets the batch's seed unless its options give one.

``--steps`` syntax: verbs separated by ``;`` (or ``,`` when a verb has no options), each with
its own options: ``"angles; motion-synergies --model myoarm --restarts 5"``; in an option,
``{trial}`` is the trial's folder and ``{input}`` its input file (``"motion-synergies;
simulate --desc {trial}/arm.json"``).
"""

import argparse
import contextlib
import importlib
import io
import os
import shlex
import shutil
import socket
import time
import uuid
import warnings
from pathlib import Path

from ..errors import SynergistError
from ..workflows import batch_index as BI

# verb -> (how the trial's input is given, what --out names)
STEP_IO = {
    "angles": ("positional", "dir"),
    "extract": ("positional", "dir"),
    "motion-synergies": ("positional", "dir"),
    "simulate": ("targets", "file"),
    "optimise": ("targets", "file"),
    "direct": ("positional+synergies", "file"),
}
STEPS = tuple(STEP_IO)
ROLLOUT_THREADS_ENV = "SYNERGIST_ROLLOUT_THREADS"


def parse_steps(text):
    """``--steps`` text -> [(verb, [option, ...]), ...]; an unknown verb, an option the verb does
    not take, or an input/--out given in the step (the batch fills those) is a one-line error."""
    if not text or not text.strip():
        raise SynergistError("--steps is empty (give e.g. 'angles; motion-synergies')")
    steps = []
    for part in text.split(";"):
        try:
            tokens = shlex.split(part)
        except ValueError as exc:
            raise SynergistError(f"--steps {part.strip()!r}: {exc}") from None
        if not tokens:
            continue
        if len(tokens) == 1 and "," in tokens[0]:
            steps.extend((v.strip(), []) for v in tokens[0].split(",") if v.strip())
        else:
            steps.append((tokens[0], tokens[1:]))
    for verb, opts in steps:
        if verb not in STEP_IO:
            raise SynergistError(f"--steps: {verb!r} is not a batch step (choose from {', '.join(STEPS)})")
        for o in opts:
            if o == "--out" or o.startswith("--out="):
                raise SynergistError(f"--steps {verb}: leave --out out (the batch writes each trial's folder)")
        _check_options(verb, opts)
    if not steps:
        raise SynergistError("--steps is empty (give e.g. 'angles; motion-synergies')")
    return steps


def _verb(verb):
    from . import VERBS

    return importlib.import_module(f".{VERBS[verb]}", __package__)


def _parser(verb):
    module = _verb(verb)
    parser = argparse.ArgumentParser(prog=f"synergist {verb}", add_help=False, exit_on_error=False)
    module.add_arguments(parser)
    return module, parser


def _has_option(parser, flag):
    return any(flag in a.option_strings for a in parser._actions)


def _check_options(verb, opts):
    """Parse a step's options with the verb's own parser on a placeholder trial (one line on error)."""
    _, parser = _parser(verb)
    argv = step_argv(verb, opts, "INPUT.c3d", "OUT", "SYNERGIES.json")
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            parser.parse_args(argv)
    except (SystemExit, argparse.ArgumentError) as exc:
        msg = " ".join((err.getvalue().strip().splitlines() or [str(exc)])[-1].split())
        raise SynergistError(f"--steps {verb} {' '.join(opts)}: {msg}") from None


def with_seed(verb, opts, seed):
    """The step's options with ``--seed SEED`` added when the verb has one and they lack it."""
    _, parser = _parser(verb)
    if seed is None or not _has_option(parser, "--seed") or any(o == "--seed" or o.startswith("--seed=")
                                                                   for o in opts):
        return list(opts)
    return list(opts) + ["--seed", str(int(seed))]


def step_argv(verb, opts, input_path, folder, synergies):
    """The verb's argv for one trial: its input, the user's options (with --seed: :func:`with_seed`),
    --synergies from an earlier step, --out."""
    how, out = STEP_IO[verb]
    argv = []
    if how.startswith("positional"):
        argv.append(str(input_path))
    else:
        argv += ["--targets", str(input_path)]
    gives_syn = any(o == "--synergies" or o.startswith("--synergies=") or o == "--emg" for o in opts)
    if how != "positional" and not gives_syn:
        if synergies is not None:
            argv += ["--synergies", str(synergies)]
        elif how == "targets":
            argv += ["--emg", str(input_path)]
    argv += [o.replace("{trial}", str(folder)).replace("{input}", str(input_path)) for o in opts]
    argv += ["--out", str(folder) if out == "dir" else str(Path(folder) / f"{verb.replace('-', '_')}.json")]
    return argv


def _one_line(exc):
    return " ".join(str(exc).split()) or type(exc).__name__


def run_trial(spec):
    """Run one trial's steps in this process; returns its batch.json record (never raises for a
    failing verb: the record says ``failed`` with the one-line error).

    ``spec``: ``name``, ``input`` (path), ``out_dir``, ``steps`` ([(verb, opts)] with the seed
    already in opts), ``record`` (the fields to carry: inputs, key, subject, ...). The verbs
    write into ``out_dir/.partial/<name>.<id>/``; when every step succeeded that folder is renamed
    to ``out_dir/<name>`` (an older result of the same name is replaced), so a trial folder is
    always complete. BLAS libraries run one thread (threadpoolctl) and MuJoCo rollouts in the
    calling thread while the trial runs. The same as :func:`run_step` for each step in turn (how
    the Dask backend runs it: one task per trial and step)."""
    state = None
    for k in range(len(spec["steps"])):
        state = run_step(spec, k, state)
    return state


def run_step(spec, k, state):
    """Step ``k`` of the trial ``spec`` (:func:`run_trial`), in this process, after ``state`` (the
    previous step's return; None for the first: the trial's folder under ``.partial`` is made).
    Returns the state for step k + 1, or, after the last step, the trial's batch.json record. A
    failed step skips the ones after it. Run again with the same ``state`` (a worker lost mid-step,
    rerun by the scheduler) it writes the same files again in the same folder."""
    from threadpoolctl import threadpool_limits

    out_dir = Path(spec["out_dir"])
    name = spec["name"]
    partial = out_dir / BI.PARTIAL
    if state is None:
        partial.mkdir(parents=True, exist_ok=True)
        tmp = partial / f"{name}.{uuid.uuid4().hex[:12]}"
        tmp.mkdir()
        state = {"tmp": str(tmp), "argvs": [], "error": None, "wall_s": 0.0, "cpu_s": 0.0, "log": [], "steps": []}
    else:
        state = {**state, "argvs": list(state["argvs"]), "log": list(state["log"]), "steps": list(state["steps"])}
    tmp = Path(state["tmp"])
    if state["error"] is None:
        verb, opts = spec["steps"][k]
        t0, c0 = time.perf_counter(), time.process_time()
        log = io.StringIO()
        old_env = os.environ.get(ROLLOUT_THREADS_ENV)
        os.environ[ROLLOUT_THREADS_ENV] = "1"
        try:
            with threadpool_limits(limits=1), contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
                syn = tmp / "synergies.json"
                argv = step_argv(verb, opts, spec["input"], tmp, syn if syn.exists() else None)
                state["argvs"].append([verb] + argv)
                module, parser = _parser(verb)
                args = _parse(parser, verb, argv)
                args.debug = False
                with warnings.catch_warnings():
                    warnings.showwarning = _warning_to(log, verb)
                    code = int(module.run(args) or 0)
                if code != 0:
                    raise SynergistError(f"{verb} exited with code {code}")
        except Exception as exc:  # a failed trial is a record, never a stopped batch
            kind = "" if isinstance(exc, (SynergistError, OSError)) else f"internal error: {type(exc).__name__}: "
            state["error"] = f"{verb}: {kind}{_one_line(exc)}"
        finally:
            if old_env is None:
                os.environ.pop(ROLLOUT_THREADS_ENV, None)
            else:
                os.environ[ROLLOUT_THREADS_ENV] = old_env
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        state["wall_s"] += wall
        state["cpu_s"] += cpu  # the worker processes' CPU time over the trial's tasks
        state["log"] += [ln for ln in log.getvalue().splitlines() if ": warning: " in ln]
        state["steps"].append({"verb": verb, "worker": _worker_name(), "wall_s": round(wall, 3)})
    if k < len(spec["steps"]) - 1:
        return state
    return _finish(spec, state, partial)


def _finish(spec, state, partial):
    """The trial's record after its last step: its folder renamed into place when every step succeeded."""
    tmp = Path(state["tmp"])
    record = dict(spec.get("record") or {}, name=spec["name"], worker=_worker_name())
    if state["error"] is None:
        try:
            files = BI.list_files(tmp)
            _replace_dir(tmp, Path(spec["out_dir"]) / spec["name"], partial)
            record.update(status="done", files=files, error=None)
        except OSError as exc:
            state["error"] = f"batch: {_one_line(exc)}"
    if state["error"] is not None:
        shutil.rmtree(tmp, ignore_errors=True)
        record.update(status="failed", files=[], error=state["error"])
    record["wall_s"] = round(state["wall_s"], 3)
    record["cpu_s"] = round(state["cpu_s"], 3)
    record["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    record["argv"] = state["argvs"]
    record["tasks"] = state["steps"]  # per step: verb, worker, wall_s
    record["warnings"] = state["log"][:20]
    return record


def _parse(parser, verb, argv):
    """The verb's arguments; a usage error (argparse exits) is a SynergistError with its line."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return parser.parse_args(argv)
    except (SystemExit, argparse.ArgumentError) as exc:
        msg = " ".join((err.getvalue().strip().splitlines() or [str(exc)])[-1].split())
        raise SynergistError(msg) from None


def _warning_to(stream, verb):
    def show(message, category, filename, lineno, file=None, line=None):
        print(f"synergist {verb}: warning: {' '.join(str(message).split())}", file=stream)

    return show


def _replace_dir(tmp, final, partial):
    """Rename the complete ``tmp`` folder to ``final``; an existing ``final`` is moved aside first
    and removed after, so ``final`` is never a half-written folder."""
    old = None
    if final.exists():
        old = partial / f"{final.name}.old.{uuid.uuid4().hex[:12]}"
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _worker_name():
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:pid{os.getpid()}"
