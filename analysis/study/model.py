"""The study's data model: subjects (height m, mass kg) with trials labelled by condition (bpy-free).

Each :class:`Trial` carries its activation envelopes A (muscles x T at ``rate_hz``) and
hand-marker trajectory (T x 3, m, z up), or the file to load them from
(``study/loading.py``). The UI fills a :class:`Study` with :meth:`Study.add_trial`;
``study/manifest.py`` parses one from a CSV or TOML manifest.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import SynergistError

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
        # an index by name, rebuilt when the list changed (a manifest of 100,000 trials looks its
        # subject up once per trial)
        index = self.__dict__.get("_index")
        if index is None or index[0] != len(self.subjects) or index[2] is not self.subjects:
            by_name = {}
            for s in self.subjects:
                by_name.setdefault(s.name, s)
            index = self.__dict__["_index"] = (len(self.subjects), by_name, self.subjects)
        s = index[1].get(name)
        if s is not None and s.name == name:
            return s
        # a miss (or a subject renamed since): the list itself decides
        return next((s for s in self.subjects if s.name == name), None)

    def add_subject(self, name, height_m, mass_kg=None, **kw):
        if self.subject(name) is not None:
            raise SynergistError(f"subject {name!r} is already in the study")
        s = Subject(name=name, height_m=_positive(height_m, f"subject {name} height_m"),
                    mass_kg=None if mass_kg is None else _positive(mass_kg, f"subject {name} mass_kg"), **kw)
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
        """Every trial once (no file twice, no trial name twice for a subject) and every subject
        with >= 2 trials in every condition; names the file/line at fault."""
        where = where or self.source or self.name
        if not self.subjects:
            raise SynergistError(f"{where}: the study has no subjects")
        self._check_duplicates(where)
        if len(self.conditions) < 2:
            raise SynergistError(f"{where}: need at least 2 conditions, got {self.conditions}")
        for s in self.subjects:
            by_cond = {}
            for t in s.trials:
                by_cond.setdefault(t.condition, []).append(t)
            for cond in self.conditions:
                trials = by_cond.get(cond, [])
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


    def _check_duplicates(self, where):
        files, names = {}, {}

        def at(t):
            return f"{where} line {t.line}" if t.line else where

        def first(t):
            return f"on line {t.line}" if t.line else f"as trial {t.name!r}"

        for s in self.subjects:
            for t in s.trials:
                key = str(Path(t.file).resolve()) if t.file else None
                if key is not None and key in files:
                    raise SynergistError(f"{at(t)}: trial file {Path(t.file).name!r} is already listed "
                                         f"{first(files[key])} (each trial once)")
                if key is not None:
                    files[key] = t
                if (s.name, t.name) in names:
                    raise SynergistError(f"{at(t)}: subject {s.name} has a second trial named {t.name!r} "
                                         f"(first {first(names[(s.name, t.name)])})")
                names[(s.name, t.name)] = t


def _positive(value, what):
    """``value`` as a finite positive float, else a SynergistError naming ``what``."""
    if isinstance(value, bool):
        raise SynergistError(f"{what} {value!r} is not a number")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SynergistError(f"{what} {value!r} is not a number") from None
    if not (np.isfinite(v) and v > 0):
        raise SynergistError(f"{what} must be positive, got {value!r}")
    return v
