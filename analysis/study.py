"""A multi-subject throwing study (thesis Chapter 3): data structure, manifest and analysis.

bpy-free. A :class:`Study` holds subjects (height m, mass kg) with trials labelled by condition;
each trial carries its activation envelopes A (muscles x T at ``rate_hz``) and hand-marker
trajectory (T x 3, m, z up), or the file to load them from. The UI fills one with
:meth:`Study.add_trial`; :func:`read_manifest` parses a CSV or TOML manifest (format in
:func:`read_manifest`). :func:`analyse` runs the whole of Chapter 3 and returns a JSON-ready
dict (see :func:`analyse` for the sections); :func:`write_outputs` writes study.json and the
PNG figures of :func:`plots.study_figures`.

Subjects are analysed concurrently (a thread pool: the heavy parts are numpy/scipy kernels
that release the GIL); ``progress`` receives one line per finished step.
"""

import concurrent.futures as cf
import contextlib
import csv
import json
import os
import re
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SynergistError
from . import kinematics, stats, strategy

SUBJECT_FIELDS = ("name", "height_m", "mass_kg", "hand_marker", "channels")
TRIAL_FIELDS = ("file", "subject", "condition", "name")
CSV_FIELDS = ("file", "subject", "condition", "height_m", "mass_kg", "hand_marker", "channels", "name")
STUDY_FIELDS = ("name", "conditions", "muscles", "hand_marker", "channels", "subsets", "lowpass_hz")
MIN_TRIALS = 2  # per subject and condition: the SD and the rank-sum tests need two


@dataclass
class Trial:
    """One throw: envelopes A (muscles x T at rate_hz) and the hand marker (T_m x 3, m)."""

    name: str
    condition: str
    A: np.ndarray = None
    rate_hz: float = 100.0
    hand_m: np.ndarray = None
    marker_rate_hz: float = 100.0
    file: str = None  # source file, loaded by :func:`load_trial` when A is None
    line: int = None  # manifest line, for error messages


@dataclass
class Subject:
    name: str
    height_m: float
    mass_kg: float = None
    hand_marker: str = "RHAND"
    channels: dict = None  # muscle -> analog channel label (None: the muscle names)
    trials: list = field(default_factory=list)
    line: int = None


@dataclass
class Study:
    """Subjects with trials; ``conditions`` orders the conditions (e.g. 2m, 4m, 7m)."""

    muscles: list
    conditions: list = field(default_factory=list)
    subjects: list = field(default_factory=list)
    subsets: dict = field(default_factory=dict)  # name -> muscle list (Tables 3.4-3.5)
    name: str = "study"
    source: str = None  # manifest path
    lowpass_hz: float = 6.0  # envelope low-pass for raw EMG files

    def subject(self, name):
        for s in self.subjects:
            if s.name == name:
                return s
        return None

    def add_subject(self, name, height_m, mass_kg=None, **kw):
        if self.subject(name) is not None:
            raise SynergistError(f"subject {name!r} is already in the study")
        s = Subject(name=name, height_m=_positive(height_m, f"subject {name} height_m"),
                    mass_kg=mass_kg, **kw)
        self.subjects.append(s)
        return s

    def add_trial(self, subject, trial):
        """Append a :class:`Trial` to a subject (by name); new conditions go last."""
        s = self.subject(subject)
        if s is None:
            raise SynergistError(f"trial {trial.name}: unknown subject {subject!r}")
        s.trials.append(trial)
        if trial.condition not in self.conditions:
            self.conditions.append(trial.condition)
        return trial

    def validate(self, where=None):
        """Every subject needs >= 2 trials in every condition; names the file/line at fault."""
        where = where or self.source or self.name
        if not self.subjects:
            raise SynergistError(f"{where}: the study has no subjects")
        if len(self.conditions) < 2:
            raise SynergistError(f"{where}: need at least 2 conditions, got {self.conditions}")
        for s in self.subjects:
            for cond in self.conditions:
                trials = [t for t in s.trials if t.condition == cond]
                if len(trials) < MIN_TRIALS:
                    at = f" line {trials[0].line}" if trials and trials[0].line else (
                        f" line {s.line}" if s.line else "")
                    raise SynergistError(f"{where}{at}: subject {s.name} has {len(trials)} trial(s) in "
                                         f"condition {cond!r}; at least {MIN_TRIALS} are needed")
        for name, muscles in self.subsets.items():
            missing = [m for m in muscles if m not in self.muscles]
            if missing:
                raise SynergistError(f"{where}: subset {name} names muscle {missing[0]!r}, not in {self.muscles}")
        return self


def _positive(value, what):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SynergistError(f"{what} {value!r} is not a number") from None
    if not (np.isfinite(v) and v > 0):
        raise SynergistError(f"{what} must be positive, got {value!r}")
    return v


# --- manifests -----------------------------------------------------------------------------

def read_manifest(path):
    """Parse a study manifest (``.csv`` or ``.toml``) into an unloaded :class:`Study`.

    CSV: a header row, then one row per trial; ``#`` lines are comments. Columns: file,
    subject, condition, height_m (required); mass_kg, hand_marker (default RHAND), name, and
    channels as ``Muscle=Label;Muscle=Label`` (default: analog channels named like the
    muscles; the first row's muscles set the study's muscles).

    TOML::

        [study]
        conditions = ["2m", "4m", "7m"]       # optional order
        muscles = ["DeltA", "DeltP", "Bic"]   # required
        hand_marker = "RCAR"                  # default RHAND
        channels = { DeltA = "Delt_ant.EMG1" } # muscle -> analog label (default same name)
        subsets = { Set2 = ["DeltA", "Bic"] }  # muscle subsets compared with the full set
        [[subject]]
        name = "S01"
        height_m = 1.78
        mass_kg = 72.0                         # hand_marker, channels may override the study's
        [[trial]]
        file = "S01/throw_2m_01.c3d"           # relative to the manifest
        subject = "S01"
        condition = "2m"

    Errors name the manifest line: a missing file, an unknown field, an unknown subject, a
    condition with fewer than 2 trials of a subject.
    """
    path = Path(path)
    if not path.is_file():
        raise SynergistError(f"{path}: no such manifest file")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        study = _read_csv(path)
    elif suffix == ".toml":
        study = _read_toml(path)
    else:
        raise SynergistError(f"{path}: unknown manifest type {suffix!r} (use .csv or .toml)")
    study.source = str(path)
    study.validate(str(path))
    if not study.muscles:  # no channel mapping: the first file's analog channel labels
        from . import recordings

        first = study.subjects[0].trials[0]
        try:
            rec = recordings.load(first.file)
        except SynergistError as exc:
            raise SynergistError(f"{path} line {first.line}: {exc}") from None
        study.muscles = [lab.strip() for lab in rec.analog_labels]
    return study


def _parse_channels(text, where):
    out = {}
    for item in filter(None, (p.strip() for p in str(text).split(";"))):
        if "=" not in item:
            raise SynergistError(f"{where}: channel mapping {item!r} is not Muscle=Label")
        muscle, label = (p.strip() for p in item.split("=", 1))
        out[muscle] = label
    return out


def _check_file(base, rel, where):
    p = (base / rel) if not Path(rel).is_absolute() else Path(rel)
    if not p.is_file():
        raise SynergistError(f"{where}: file {rel!r} does not exist")
    return str(p)


def _read_csv(path):
    base = path.parent
    with open(path, newline="", encoding="utf-8") as handle:
        lines = [(i + 1, ln) for i, ln in enumerate(handle) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise SynergistError(f"{path}: empty manifest")
    rows = list(csv.reader([ln for _, ln in lines]))
    header_line, header = lines[0][0], [h.strip() for h in rows[0]]
    for h in header:
        if h not in CSV_FIELDS:
            raise SynergistError(f"{path} line {header_line}: unknown field {h!r} "
                                 f"(expected {', '.join(CSV_FIELDS)})")
    for need in ("file", "subject", "condition", "height_m"):
        if need not in header:
            raise SynergistError(f"{path} line {header_line}: missing column {need!r}")
    study = Study(muscles=[], name=path.stem)
    for (lineno, _), row in zip(lines[1:], rows[1:]):
        where = f"{path} line {lineno}"
        if len(row) != len(header):
            raise SynergistError(f"{where}: {len(row)} fields, the header has {len(header)}")
        rec = {h: v.strip() for h, v in zip(header, row)}
        channels = _parse_channels(rec.get("channels", ""), where) or None
        if not study.muscles:
            study.muscles = list(channels) if channels else []
        s = study.subject(rec["subject"])
        height = _positive(rec["height_m"], f"{where}: height_m")
        mass = float(rec["mass_kg"]) if rec.get("mass_kg") else None
        if s is None:
            s = study.add_subject(rec["subject"], height, mass, hand_marker=rec.get("hand_marker") or "RHAND",
                                  channels=channels, line=lineno)
        elif abs(s.height_m - height) > 1e-9:
            raise SynergistError(f"{where}: subject {s.name} height {height} m differs from "
                                 f"{s.height_m} m on line {s.line}")
        file = _check_file(base, rec["file"], where)
        if not rec["condition"]:
            raise SynergistError(f"{where}: empty condition")
        name = rec.get("name") or Path(rec["file"]).stem
        study.add_trial(s.name, Trial(name=name, condition=rec["condition"], file=file, line=lineno))
    if not study.subjects:
        raise SynergistError(f"{path}: no trials after the header")
    return study


def _table_lines(text, header):
    """Line numbers (1-based) of each ``[[header]]`` table and of the keys inside it."""
    out = []
    current = None
    for i, ln in enumerate(text.splitlines(), start=1):
        s = ln.strip()
        if s.startswith("["):
            current = {"line": i, "keys": {}} if s.replace(" ", "") == f"[[{header}]]" else None
            if current is not None:
                out.append(current)
        elif current is not None:
            m = re.match(r"([A-Za-z0-9_\-]+)\s*=", s)
            if m:
                current["keys"].setdefault(m.group(1), i)
    return out


def _read_toml(path):
    text = path.read_text(encoding="utf-8")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SynergistError(f"{path}: not valid TOML ({exc})") from None
    base = path.parent
    head = doc.get("study", {})
    for key in doc:
        if key not in ("study", "subject", "trial"):
            raise SynergistError(f"{path} line {_key_line(text, key)}: unknown table {key!r} "
                                 "(expected [study], [[subject]], [[trial]])")
    for key in head:
        if key not in STUDY_FIELDS:
            raise SynergistError(f"{path} line {_key_line(text, key)}: unknown study field {key!r} "
                                 f"(expected {', '.join(STUDY_FIELDS)})")
    muscles = list(head.get("muscles", []))
    if not muscles:
        raise SynergistError(f"{path}: [study] needs muscles = [...]")
    study = Study(muscles=muscles, conditions=list(head.get("conditions", [])), name=head.get("name", path.stem),
                  subsets={k: list(v) for k, v in head.get("subsets", {}).items()},
                  lowpass_hz=float(head.get("lowpass_hz", 6.0)))
    sub_lines = _table_lines(text, "subject")
    for k, rec in enumerate(doc.get("subject", [])):
        info = sub_lines[k] if k < len(sub_lines) else {"line": None, "keys": {}}
        for key in rec:
            if key not in SUBJECT_FIELDS:
                raise SynergistError(f"{path} line {info['keys'].get(key, info['line'])}: unknown subject "
                                     f"field {key!r} (expected {', '.join(SUBJECT_FIELDS)})")
        where = f"{path} line {info['line']}"
        for need in ("name", "height_m"):
            if need not in rec:
                raise SynergistError(f"{where}: subject without {need}")
        if study.subject(rec["name"]) is not None:
            raise SynergistError(f"{where}: subject {rec['name']!r} is defined twice")
        study.add_subject(rec["name"], _positive(rec["height_m"], f"{where}: height_m"), rec.get("mass_kg"),
                          hand_marker=rec.get("hand_marker", head.get("hand_marker", "RHAND")),
                          channels=rec.get("channels", head.get("channels")), line=info["line"])
    trial_lines = _table_lines(text, "trial")
    for k, rec in enumerate(doc.get("trial", [])):
        info = trial_lines[k] if k < len(trial_lines) else {"line": None, "keys": {}}
        for key in rec:
            if key not in TRIAL_FIELDS:
                raise SynergistError(f"{path} line {info['keys'].get(key, info['line'])}: unknown trial "
                                     f"field {key!r} (expected {', '.join(TRIAL_FIELDS)})")
        where = f"{path} line {info['line']}"
        for need in ("file", "subject", "condition"):
            if need not in rec:
                raise SynergistError(f"{where}: trial without {need}")
        if study.subject(rec["subject"]) is None:
            raise SynergistError(f"{where}: trial of unknown subject {rec['subject']!r}")
        file = _check_file(base, rec["file"], f"{path} line {info['keys'].get('file', info['line'])}")
        study.add_trial(rec["subject"], Trial(name=rec.get("name", Path(rec["file"]).stem),
                                              condition=str(rec["condition"]), file=file, line=info["line"]))
    return study


def _key_line(text, key):
    for i, ln in enumerate(text.splitlines(), start=1):
        s = ln.strip()
        if re.match(rf"(\[+\s*)?{re.escape(key)}\b", s):
            return i
    return "?"


# --- loading raw files ---------------------------------------------------------------------

def load_trial(trial, subject, study):
    """Fill trial.A (envelopes, muscles x T at the marker rate) and trial.hand_m from its file.

    Uses :mod:`recordings` (C3D / CSV; channels picked by label: ``subject.channels`` muscle ->
    label, default the muscle name) and the envelope chain of :mod:`emg`. Marker units of the
    file (mm, cm, m) are converted to m.
    """
    from . import recordings

    where = f"{trial.file}" + (f" (manifest line {trial.line})" if trial.line else "")
    channels = subject.channels or {m: m for m in study.muscles}
    missing = [m for m in study.muscles if m not in channels]
    if missing:
        raise SynergistError(f"{where}: no channel mapping for muscle {missing[0]!r}")
    try:
        rec = recordings.load(trial.file)
        labels, _, raw, _ = recordings.select(rec, channels=[channels[m] for m in study.muscles])
    except SynergistError as exc:
        raise SynergistError(f"{where}: {exc}") from None
    if len(labels) < len(study.muscles):
        raise SynergistError(f"{where}: an EMG channel of {study.muscles} is all zero")
    if rec.points is None or subject.hand_marker not in rec.point_labels:
        raise SynergistError(f"{where}: no hand marker {subject.hand_marker!r} "
                             f"(markers: {', '.join(rec.point_labels)[:200]})")
    scale = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}.get(rec.point_units.strip().lower(), 1e-3)
    trial.hand_m = rec.points[:, rec.point_labels.index(subject.hand_marker)] * scale
    trial.marker_rate_hz = float(rec.point_rate)
    trial.A = _envelopes(raw, float(rec.analog_rate), trial.marker_rate_hz, trial.hand_m.shape[0],
                         study.lowpass_hz, where)
    trial.rate_hz = trial.marker_rate_hz
    return trial


def _envelopes(raw, rate_hz, out_rate_hz, frames, lowpass_hz, where):
    """Raw EMG (channels x samples) -> envelopes at the marker rate, ``frames`` samples long."""
    from . import emg

    settings = emg.Settings(lowpass_hz=lowpass_hz, rate_hz=out_rate_hz, normalise=None)
    try:
        env, rate_out, _ = emg.envelope(raw, rate_hz, settings, what=where)
    except SynergistError as exc:
        raise SynergistError(f"{where}: {exc}") from None
    if env.shape[1] >= frames:
        return env[:, :frames]
    return np.pad(env, ((0, 0), (0, frames - env.shape[1])), mode="edge")


# --- analysis ------------------------------------------------------------------------------

def _normalised_A(subject, muscles):
    """Each muscle scaled by its peak over all of the subject's trials (thesis 2: per subject)."""
    mats = []
    for t in subject.trials:
        A = np.asarray(t.A, dtype=float)
        if A.ndim != 2 or A.shape[0] != len(muscles):
            raise SynergistError(f"subject {subject.name} trial {t.name}: A has shape {A.shape}, "
                                 f"expected {len(muscles)} muscles x samples")
        mats.append(np.clip(A, 0.0, None))
    peak = np.max([m.max(axis=1) for m in mats], axis=0)
    for i, p in enumerate(peak):
        if not p > 0:
            raise SynergistError(f"subject {subject.name}: muscle {muscles[i]} is zero in every trial")
    return [m / peak[:, None] for m in mats]


def _split(C, lengths):
    return np.split(C, np.cumsum(lengths)[:-1], axis=1)


def _per_condition(Cs, conds, conditions, points):
    """Time-normalised mean/SD, Eq 3.8 energy and per-trial energies of coefficient trials."""
    out = {}
    for cond in conditions:
        trials = [c for c, k in zip(Cs, conds) if k == cond]
        tn = np.stack([stats.time_normalise(c, points) for c in trials])  # trials x N x points
        per_trial = np.array([np.sum(c * c, axis=1) for c in trials])  # trials x N
        out[cond] = {"mean": tn.mean(axis=0), "sd": tn.std(axis=0, ddof=1),
                     "energy": stats.energy(trials), "trial_energy": per_trial}
    return out


def _xcorr_between(curves_by_cond, n):
    """Table 3.6-style: peak cross-correlation and lag between conditions, per synergy."""
    return [stats.xcorr_pairs({c: v[i] for c, v in curves_by_cond.items()}) for i in range(n)]


def _subject_job(s, study, n_max, rule, restarts, seed, nmf_kw):
    from . import nmf

    t0 = time.perf_counter()
    for t in s.trials:
        if t.A is None:
            load_trial(t, s, study)
    mats = _normalised_A(s, study.muscles)
    A = np.concatenate(mats, axis=1)
    sw = nmf.sweep(A, n_max, rule=rule, restarts=restarts, seed=seed, **nmf_kw)
    releases = {}
    for t in s.trials:
        if t.hand_m is None:
            raise SynergistError(f"subject {s.name} trial {t.name}: no hand-marker trajectory")
        try:
            rel = kinematics.release(t.hand_m, t.marker_rate_hz, s.height_m)
        except SynergistError as exc:
            raise SynergistError(f"subject {s.name} trial {t.name}: {exc}") from None
        releases.setdefault(t.condition, []).append((t.name, rel))
    return {"mats": mats, "sweep": sw, "releases": releases, "seconds": time.perf_counter() - t0}


def _subset_job(mats, idx, n, restarts, seed, nmf_kw):
    from . import nmf

    return nmf.factorise(np.concatenate([m[idx] for m in mats], axis=1), n, restarts=restarts,
                         seed=seed, **nmf_kw)[0]


def _factorise_job(A, k, restarts, seed, nmf_kw):
    from . import nmf

    return nmf.factorise(A, k, restarts=restarts, seed=seed, **nmf_kw)


def _sweep_result(models, rule):
    """An nmf.SweepResult from the models N = 1..len(models), as nmf.sweep builds it."""
    from . import nmf

    infos = [m[2] for m in models]
    r2, vaf = [i["r2"] for i in infos], [i["vaf"] for i in infos]
    chosen = nmf.choose_order(r2, vaf, rule)
    return nmf.SweepResult(n=chosen, W=models[chosen - 1][0], C=models[chosen - 1][1], rule=rule, r2=r2,
                           vaf=vaf, r2_muscle=[i["r2_muscle"] for i in infos],
                           vaf_muscle=[i["vaf_muscle"] for i in infos], loss=[i["loss"] for i in infos],
                           models=models)


class _SingleThreadBLAS:
    """Best effort: numpy's bundled OpenBLAS runs one thread while a worker pool is busy, so
    that pool workers x BLAS threads do not oversubscribe the cores (a no-op where numpy is
    built otherwise, e.g. inside Blender)."""

    def __enter__(self):
        self.lib, self.before = None, None
        try:
            import ctypes
            import glob

            libs = glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs", "libopenblas*"))
            if libs:
                lib = ctypes.CDLL(libs[0])
                for suffix in ("64_", ""):
                    get = getattr(lib, f"openblas_get_num_threads{suffix}", None)
                    put = getattr(lib, f"openblas_set_num_threads{suffix}", None)
                    if get is not None and put is not None:
                        self.lib, self.before, self.put = lib, int(get()), put
                        put(1)
                        break
        except OSError:
            self.lib = None
        return self

    def __exit__(self, *exc):
        if self.lib is not None:
            self.put(self.before)
        return False


NMF_DEFAULTS = {"tol": 1e-4}  # stop at a relative loss decrease < 1e-4 per iteration


def analyse(study, n=None, n_max=None, rule="slope", restarts=10, seed=0, ks=None, points=101,
            kmeans_restarts=10, standardise="unit", workers=None, executor="thread", progress="print",
            nmf_kw=None, reference_W=None):
    """Chapter 3 on a study; returns a JSON-ready dict.

    - n: the common number of synergies (default: the most frequent per-subject choice of
      ``rule`` over N = 1..n_max; n_max defaults to min(muscles - 1, 5), below the six muscles
      of the character); ``restarts`` / ``seed`` / ``nmf_kw`` go to the NMF (``nmf_kw``
      defaults to :data:`NMF_DEFAULTS`: on the demo study r2 agrees with tol 1e-6 to 4
      decimals, several times faster).
    - workers / executor: subjects run concurrently in a pool of ``workers`` (default the CPU
      count) threads ("thread") or processes ("process", forked; not inside Blender).
    - ks: k values of the k-means sweep (default 2..min(10, pool size - 1)).
    - points: samples of the time-normalised coefficients (0..100 % of the throw).
    - reference_W (muscles x N): orders W_All's synergies by best match to these columns
      (e.g. agonist first); by default they go by decreasing energy of C_All.

    Sections: subjects (per subject: sweep r2/vaf, chosen N, W_s, release features per trial,
    Eq 3.1 vector, rank-sum tests of v and h and of energy between conditions, coefficient
    means/SD/energy, Table 3.6 cross-correlations), kinematics (Eq 3.2 vector and the
    task-space clustering), common (method 1: W_All, r2, C_All means/SD per condition, energy,
    Tables 3.7-3.8), clustering (method 2: silhouette_by_k, best_k, W_kmeans, the dendrogram,
    w_all_vs_kmeans_dot), subsets (Tables 3.4-3.5) and the settings with the seed.
    """
    say = (lambda msg: print(msg, flush=True)) if progress == "print" else (progress or (lambda msg: None))
    t_start = time.perf_counter()
    study.validate()
    muscles, conditions = list(study.muscles), list(study.conditions)
    D = len(muscles)
    if D < 2:
        raise SynergistError(f"study {study.name}: need at least 2 muscles, got {D}")
    n_max = int(n_max or min(D - 1, 5))
    if n is not None:
        n = int(n)
        if not 1 <= n < D:
            raise SynergistError(f"study {study.name}: n = {n} synergies must be in 1..{D - 1}")
        n_max = max(n_max, n)
    n_max = min(n_max, D)
    if rule == "slope" and n_max < 3:
        rule = "vaf"
    nmf_kw = dict(NMF_DEFAULTS if nmf_kw is None else nmf_kw)
    workers = int(workers or os.cpu_count() or 1)

    say(f"study {study.name}: {len(study.subjects)} subjects, "
        f"{sum(len(s.trials) for s in study.subjects)} trials, {D} muscles, {workers} workers")
    if executor == "process":
        import multiprocessing

        pool_ctx = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))
    elif executor == "thread":
        pool_ctx = cf.ThreadPoolExecutor(max_workers=workers)
    else:
        raise SynergistError(f"executor {executor!r}: use 'thread' or 'process'")
    with pool_ctx as pool, (_SingleThreadBLAS() if workers > 1 else contextlib.nullcontext()):
        futures = {pool.submit(_subject_job, s, study, n_max, rule, restarts, seed, nmf_kw): s
                   for s in study.subjects}
        jobs = {}
        for fut in cf.as_completed(futures):
            s = futures[fut]
            jobs[s.name] = fut.result()
            say(f"  subject {s.name}: N = {jobs[s.name]['sweep'].n} "
                f"(r2 {jobs[s.name]['sweep'].r2[jobs[s.name]['sweep'].n - 1]:.3f}) "
                f"in {jobs[s.name]['seconds']:.1f} s [{len(jobs)}/{len(futures)}]")
        chosen = [jobs[s.name]["sweep"].n for s in study.subjects]
        if n is None:
            counts = np.bincount(chosen)
            n = int(np.argmax(counts))  # the most frequent order; ties go to the smaller N
        # Method 1 (d'Avella 2003): NMF on every trial of every subject, and the subsets.
        A_all = np.concatenate([np.concatenate(jobs[s.name]["mats"], axis=1) for s in study.subjects], axis=1)
        # One job per model order, so that the largest factorisation uses every worker.
        fut_all = [pool.submit(_factorise_job, A_all, k, restarts, seed, nmf_kw) for k in range(1, n_max + 1)]
        fut_sub = {name: [pool.submit(_subset_job, jobs[s.name]["mats"], [muscles.index(m) for m in sub],
                                      n, restarts, seed, nmf_kw) for s in study.subjects]
                   for name, sub in study.subsets.items() if n < len(sub)}
        sweep_all = _sweep_result([f.result() for f in fut_all], rule)
        say(f"  all subjects: N = {sweep_all.n} by {rule}, using N = {n} "
            f"(r2 {sweep_all.r2[n - 1]:.3f}) [{A_all.shape[1]} samples]")
        subset_W = {name: [f.result() for f in fs] for name, fs in fut_sub.items()}
    W_all, C_all, info_all = sweep_all.model(n)
    if reference_W is not None:
        ref = np.asarray(reference_W, dtype=float)
        if ref.shape != W_all.shape:
            raise SynergistError(f"reference_W has shape {ref.shape}, expected {W_all.shape} (muscles x N)")
        order, _ = strategy.match(ref, W_all, score="dot")
        W_all, C_all = W_all[:, order], C_all[order]

    result = {"name": study.name, "source": study.source, "muscles": muscles, "conditions": conditions,
              "n": n, "settings": {"seed": seed, "n_max": n_max, "rule": rule, "restarts": restarts,
                                   "points": points, "kmeans_restarts": kmeans_restarts,
                                   "kmeans_iterations": strategy.KMEANS_ITERATIONS,
                                   "standardise": standardise, "workers": workers,
                                   "executor": executor, "nmf": nmf_kw}}
    # Per subject: W_s ordered like W_All, coefficients per condition, kinematics.
    subjects, W_pool, pool_names = [], [], []
    C_all_trials = _split(C_all, [m.shape[1] for s in study.subjects for m in jobs[s.name]["mats"]])
    offset = 0
    common_by_subject = {}
    for s in study.subjects:
        job = jobs[s.name]
        W_s, C_s, info_s = job["sweep"].model(n)
        order, dots = strategy.match(W_all, W_s, score="dot")
        W_s, C_s = W_s[:, order], C_s[order]
        lengths = [m.shape[1] for m in job["mats"]]
        conds = [t.condition for t in s.trials]
        per = _per_condition(_split(C_s, lengths), conds, conditions, points)
        mine = C_all_trials[offset:offset + len(s.trials)]
        offset += len(s.trials)
        common_by_subject[s.name] = _per_condition(mine, conds, conditions, points)
        rel = job["releases"]
        feats = kinematics.feature_vector({c: [r for _, r in rel[c]] for c in conditions}, conditions)
        for i in range(n):
            W_pool.append(W_s[:, i])
            pool_names.append(f"{s.name} W{i + 1}")
        subjects.append({
            "name": s.name, "height_m": s.height_m, "mass_kg": s.mass_kg, "trials": len(s.trials),
            "sweep": {"n": job["sweep"].n, "rule": rule, "r2": job["sweep"].r2, "vaf": job["sweep"].vaf},
            "r2": info_s["r2"], "W": W_s, "dot_with_W_all": dots,
            "release": {c: [{"trial": name, "t_rel_s": r.t_rel_s, "v_mps": r.v_mps, "h_ratio": r.h_ratio}
                            for name, r in rel[c]] for c in conditions},
            "features": feats,
            "ranksum_v": stats.ranksum_pairs({c: [r.v_mps for _, r in rel[c]] for c in conditions}),
            "ranksum_h": stats.ranksum_pairs({c: [r.h_ratio for _, r in rel[c]] for c in conditions}),
            "coefficients": {c: {"mean": per[c]["mean"], "sd": per[c]["sd"]} for c in conditions},
            "energy": {c: per[c]["energy"] for c in conditions},
            "ranksum_energy": [stats.ranksum_pairs({c: per[c]["trial_energy"][:, i] for c in conditions})
                               for i in range(n)],
            "xcorr_conditions": _xcorr_between({c: per[c]["mean"] for c in conditions}, n),
            "seconds": job["seconds"],
        })
    result["subjects"] = subjects
    result["kinematics"] = _kinematics_all(subjects, conditions, seed, kmeans_restarts)
    result["common"] = _method1(W_all, info_all, sweep_all, common_by_subject, study, conditions, n)
    say(f"  method 1: W_All r2 {info_all['r2']:.3f}")
    result["clustering"] = _method2(np.array(W_pool), pool_names, W_all, n, ks, seed, kmeans_restarts, standardise)
    clus = result["clustering"]
    say(f"  method 2: best k = {clus['best_k']} (silhouette {clus['best_silhouette']:.3f}, "
        f"{clus['interpretation']}), W_All . W_kmeans = {np.round(clus['w_all_vs_kmeans_dot'], 3).tolist()}")
    result["subsets"] = _subsets(subset_W, study, subjects, n)
    result["release_speed_by_condition"] = dict(result["kinematics"]["all"]["v_mps"])
    result["release_height_by_condition"] = dict(result["kinematics"]["all"]["h_ratio"])
    result["energy_by_condition"] = {c: result["common"]["energy"][c]["mean"] for c in conditions}
    result["seconds"] = time.perf_counter() - t_start
    say(f"study {study.name}: done in {result['seconds']:.1f} s")
    return jsonable(result)


def _kinematics_all(subjects, conditions, seed, kmeans_restarts):
    feats = [s["features"] for s in subjects]
    out = {"all": kinematics.feature_vector_all(feats, conditions)}
    # Task-space strategy (3.6.2.1): cluster the subjects' Eq 3.1 vectors, z-scored per feature.
    X = np.array([f["vector"] for f in feats])
    if X.shape[0] >= 4:
        sd = X.std(axis=0, ddof=1)
        Z = (X - X.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
        sweep = strategy.kmeans_sweep(Z, range(2, min(6, X.shape[0])), seed=seed, restarts=kmeans_restarts)
        h = strategy.hierarchical(Z)
        out["clustering"] = {"silhouette_by_k": {str(k): v["silhouette"] for k, v in sweep["by_k"].items()},
                             "sizes_by_k": {str(k): v["sizes"] for k, v in sweep["by_k"].items()},
                             "best_k": sweep["best_k"], "best_silhouette": sweep["best_silhouette"],
                             "interpretation": sweep["interpretation"],
                             "single_strategy": sweep["best_silhouette"] < 0.71,
                             "dendrogram": h["dendrogram"], "heights": h["heights"]}
    return out


def _method1(W_all, info_all, sweep_all, by_subject, study, conditions, n):
    names = [s.name for s in study.subjects]
    coeff, energy, inter_subject = {}, {}, {}
    for c in conditions:
        means = np.stack([by_subject[s][c]["mean"] for s in names])  # subjects x N x points
        coeff[c] = {"mean": means.mean(axis=0), "sd": means.std(axis=0, ddof=1) if len(names) > 1 else 0 * means[0],
                    "by_subject": means}
        e = np.stack([by_subject[s][c]["energy"] for s in names])
        energy[c] = {"mean": e.mean(axis=0), "sd": e.std(axis=0, ddof=1) if len(names) > 1 else 0 * e[0],
                     "by_subject": e}
        # Table 3.7: between every pair of subjects' mean c_i at this condition.
        if len(names) > 1:
            per_syn = []
            for i in range(n):
                pairs = stats.xcorr_pairs({s: means[k, i] for k, s in enumerate(names)})
                corr = [p["corr"] for p in pairs.values()]
                lag = [p["lag"] for p in pairs.values()]
                per_syn.append({"corr_mean": float(np.mean(corr)), "corr_sd": stats.mean_sd(corr)[1],
                                "lag_mean": float(np.mean(lag)), "lag_sd": stats.mean_sd(lag)[1]})
            inter_subject[c] = per_syn
    # Table 3.8: C_bar_All (mean over subjects) between conditions.
    inter_condition = _xcorr_between({c: coeff[c]["mean"] for c in conditions}, n)
    summary = []
    for i in range(n):
        corr = [p["corr"] for p in inter_condition[i].values()]
        lag = [p["lag"] for p in inter_condition[i].values()]
        summary.append({"corr_mean": float(np.mean(corr)), "corr_sd": stats.mean_sd(corr)[1],
                        "lag_mean": float(np.mean(lag)), "lag_sd": stats.mean_sd(lag)[1]})
    ranks = [stats.ranksum_pairs({c: energy[c]["by_subject"][:, i] for c in conditions}) for i in range(n)] \
        if len(names) > 1 else None
    return {"W_all": W_all, "r2": info_all["r2"], "vaf": info_all["vaf"],
            "sweep": {"n": sweep_all.n, "r2": sweep_all.r2, "vaf": sweep_all.vaf},
            "coefficients": {c: {"mean": coeff[c]["mean"], "sd": coeff[c]["sd"]} for c in conditions},
            "coefficients_by_subject": {c: coeff[c]["by_subject"] for c in conditions},
            "energy": energy, "ranksum_energy_subjects": ranks, "xcorr_subjects": inter_subject,
            "xcorr_conditions": inter_condition, "xcorr_conditions_summary": summary}


def _method2(W_pool, pool_names, W_all, n, ks, seed, kmeans_restarts, standardise):
    X = strategy.standardise(W_pool.T, standardise).T  # rows: standardised w_i
    unit = strategy.standardise(W_pool.T, "unit").T
    ks = list(ks) if ks is not None else list(range(2, min(10, X.shape[0] - 1) + 1))
    sweep = strategy.kmeans_sweep(X, ks, seed=seed, restarts=kmeans_restarts)
    h = strategy.hierarchical(X, k=n if n >= 2 else None)
    out = {"pool_names": pool_names, "pool": X, "ks": ks,
           "silhouette_by_k": {str(k): v["silhouette"] for k, v in sweep["by_k"].items()},
           "silhouette_per_cluster_by_k": {str(k): v["per_cluster"] for k, v in sweep["by_k"].items()},
           "sizes_by_k": {str(k): v["sizes"] for k, v in sweep["by_k"].items()},
           "best_k": sweep["best_k"], "best_silhouette": sweep["best_silhouette"],
           "interpretation": sweep["interpretation"], "linkage": h["linkage"], "dendrogram": h["dendrogram"],
           "heights": h["heights"], "hierarchical_labels_at_n": h["labels"]}
    if n in sweep["by_k"]:
        labels = np.asarray(sweep["by_k"][n]["labels"])
        # W_kmeans: the clusters' mean unit-norm synergy (= the centroids for 'unit'), matched to W_All.
        W_km = strategy.standardise(np.stack([unit[labels == c].mean(axis=0) for c in range(n)], axis=1))
        order, dots = strategy.match(W_all, W_km, score="dot")
        relabel = {old: new for new, old in enumerate(order)}
        out.update(W_kmeans=W_km[:, order], w_all_vs_kmeans_dot=dots, labels_at_n=[relabel[c] for c in labels],
                   hierarchical_agreement=strategy.label_agreement(labels, h["labels"]))
    else:
        out.update(W_kmeans=None, w_all_vs_kmeans_dot=[], labels_at_n=None, hierarchical_agreement=None)
    return out


def _subsets(subset_W, study, subjects, n):
    out = {}
    for name, Ws in subset_W.items():
        sub = study.subsets[name]
        rhos = []
        for W_sub, s in zip(Ws, subjects):
            _, rho = strategy.subset_similarity(W_sub, sub, np.asarray(s["W"]), study.muscles)
            rhos.append(rho)
        rhos = np.array(rhos)
        out[name] = {"muscles": sub, "rho_by_subject": rhos, "rho_mean": rhos.mean(axis=0)}
    return out


def jsonable(obj):
    """numpy arrays and scalars -> lists and floats, recursively (dict keys -> str)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if np.isfinite(v) else None
    return obj


def write_outputs(result, out_dir, figures=True):
    """Write out_dir/study.json and (``figures``) the PNG plots; returns name -> path."""
    from . import plots

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    if figures:
        paths = plots.write_figures(plots.study_figures(result), out)
    result = dict(result, figures={k: Path(p).name for k, p in paths.items()})
    (out / "study.json").write_text(json.dumps(result, indent=1))
    paths["study.json"] = str(out / "study.json")
    return paths
