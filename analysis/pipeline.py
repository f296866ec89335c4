"""The whole analysis stage in one call: recordings -> envelopes -> synergies (bpy-free).

:func:`load_trials` reads files into trials (channels chosen by label, never by position);
:func:`extract` runs the EMG chain (:mod:`.emg`) on them, concatenates the envelopes along
time (A, muscles x samples), sweeps N = 1..n_max with NMF (:mod:`.nmf`) and splits C back
into trials. Used by the ``extract`` verb and the Blender layer.
"""

import re
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import defaults
from ..errors import SynergistError
from . import emg, nmf, recordings


@dataclass
class TrialCoefficients:
    name: str
    condition: str
    subject: str
    rate: float  # Hz of C (None when time-normalised)
    C: np.ndarray  # N x samples
    A: np.ndarray = field(repr=False, default=None)  # muscles x samples (envelopes)
    t0_s: float = 0.0
    duration_s: float = 0.0


@dataclass
class Extraction:
    """Result of :func:`extract`; curves r2 / vaf are over N = 1..n_max."""

    muscles: list
    n: int
    W: np.ndarray
    trials: list  # TrialCoefficients
    r2: list
    vaf: list
    r2_muscle: list
    vaf_muscle: list
    rule: str
    settings: dict
    seed: int
    restarts: int
    seconds: float
    warnings: list = field(default_factory=list)
    excluded: list = field(default_factory=list)  # [(trial, label, reason)]
    sweep: object = field(repr=False, default=None)

    def to_json(self):
        """The synergies.json content (plain lists and numbers)."""
        return {
            "muscles": list(self.muscles), "n_synergies": int(self.n),
            "W": np.asarray(self.W).tolist(), "r2": [float(x) for x in self.r2],
            "vaf": [float(x) for x in self.vaf], "r2_muscle": self.r2_muscle,
            "vaf_muscle": self.vaf_muscle, "rule": self.rule, "settings": self.settings,
            "trials": [{"name": t.name, "condition": t.condition, "subject": t.subject,
                        "rate": t.rate, "t0_s": t.t0_s, "duration_s": t.duration_s,
                        "C": np.asarray(t.C).tolist()} for t in self.trials],
            "seconds": round(float(self.seconds), 4), "seed": int(self.seed),
            "restarts": int(self.restarts), "warnings": list(self.warnings),
            "excluded": [list(e) for e in self.excluded],
        }


_DISTANCE = re.compile(r"^\d+(?:\.\d+)?m$")


def condition_from_name(path):
    """A distance-like token of the file name (``throw_2m_01.c3d`` -> ``2m``), else ''."""
    for token in re.split(r"[_\-\s.]+", Path(path).stem):
        if _DISTANCE.match(token):
            return token
    return ""


def load_trials(paths, *, channels=None, muscles=None, condition=None, subject=None,
                window=None, events=None):
    """Trials from files: one per path; ``condition`` None infers it from each file name.

    ``channels`` None (with ``muscles`` None) is the default channel choice of
    :func:`.emg_channels.default_choice` (via :func:`.recordings.select`): the channels that look
    like EMG; a file with none is a one-line error listing its labels.
    Returns (trials, excluded) with excluded = [(trial, label, reason)].
    """
    if not paths:
        raise SynergistError("no input files given")
    trials = []
    excluded = []
    for p in paths:
        rec = recordings.load(p)
        cond = condition if condition is not None else condition_from_name(p)
        tr = recordings.make_trial(rec, cond, channels=channels, muscles=muscles,
                                   subject=subject, window=window, events=events)
        excluded += [(tr.name, lab, why) for lab, why in tr.excluded]
        trials.append(tr)
    # Channels excluded in one trial must go in all of them (same muscles everywhere).
    common = [m for m in trials[0].muscles if all(m in t.muscles for t in trials)]
    if not common:
        raise SynergistError("no muscle is present in every trial")
    for tr in trials:
        if tr.muscles != common:
            dropped = [m for m in tr.muscles if m not in common]
            for m in dropped:
                excluded.append((tr.name, tr.labels[tr.muscles.index(m)], "missing in another trial"))
            idx = [tr.muscles.index(m) for m in common]
            tr.data = tr.data[idx]
            tr.labels = [tr.labels[i] for i in idx]
            tr.muscles = list(common)
    return trials, excluded


def extract(trials, settings=None, *, n="auto", rule="slope", n_max=None, restarts=20, seed=0,
            threshold=None, excluded=None, progress=None):
    """EMG chain + NMF sweep on ``trials`` (recordings.Trial list, all with the same muscles).

    ``n``: "auto" (choose by ``rule``) or an int (fixed order; the curves are still computed).
    ``n_max``: largest N of the sweep (default: the number of muscles, at most 10).
    ``progress(done, total)`` is called after each order N of the sweep (it may raise to cancel).
    Returns an :class:`Extraction`.
    """
    t0 = time.perf_counter()
    settings = settings or emg.Settings()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        envs, applied = emg.process(trials, settings)
    notes = sorted({str(w.message) for w in caught})
    for msg in notes:  # pass them on to the caller too
        warnings.warn(msg, emg.EMGWarning, stacklevel=2)
    muscles = envs[0].muscles
    A = np.concatenate([e.data for e in envs], axis=1)
    D = len(muscles)
    if n_max is None:
        n_max = min(D, defaults.EXTRACT["n_max"])
    if n != "auto":
        try:
            n = int(n)
        except (TypeError, ValueError):
            raise SynergistError(f"n={n!r}: give 'auto' or a number of synergies") from None
        if n < 1 or n > D:
            raise SynergistError(f"n={n}: the number of synergies must be 1..{D} (the muscles)")
        n_max = max(int(n_max), n)
        rule_used = "fixed"
    else:
        rule_used = rule
    if rule_used == "slope" and n_max < 3:
        raise SynergistError(f"rule 'slope' needs at least 3 muscles to compare orders, got {D}")
    res = nmf.sweep(A, n_max, rule=rule_used, restarts=restarts, seed=seed, threshold=threshold,
                    n=n if rule_used == "fixed" else None, progress=progress)
    out = []
    start = 0
    for e in envs:
        k = e.data.shape[1]
        out.append(TrialCoefficients(name=e.name, condition=e.condition, subject=e.subject,
                                     rate=e.rate, C=res.C[:, start:start + k], A=e.data,
                                     t0_s=e.t0_s, duration_s=e.duration_s))
        start += k
    applied = dict(applied)
    applied["nmf"] = {"algorithm": res.model(res.n)[2]["method"], "restarts": int(restarts),
                      "seed": int(seed), "n_max": int(n_max), "rule": rule_used,
                      "threshold": threshold, "samples": int(A.shape[1])}
    return Extraction(muscles=list(muscles), n=res.n, W=res.W, trials=out, r2=res.r2, vaf=res.vaf,
                      r2_muscle=res.r2_muscle, vaf_muscle=res.vaf_muscle, rule=rule_used,
                      settings=applied, seed=int(seed), restarts=int(restarts),
                      seconds=time.perf_counter() - t0, warnings=notes,
                      excluded=list(excluded or []), sweep=res)
