"""A multi-subject throwing study (thesis Chapter 3), bpy-free, one module per purpose:

- ``model.py``: :class:`Study`, :class:`Subject`, :class:`Trial` (the data);
- ``manifest.py``: :func:`read_manifest` (CSV / TOML manifests -> an unloaded Study);
- ``loading.py``: :func:`load_trial` (a trial's C3D / CSV -> envelopes and hand marker);
- ``analysis.py``: :func:`analyse` (the whole of Chapter 3 -> a JSON-ready dict);
- ``writing.py``: :func:`write_outputs` (study.json and the PNG figures of
  ``analysis/plots.study_figures``), :func:`jsonable`.

Every public name is importable from ``analysis.study`` itself.
"""

from .analysis import NMF_DEFAULTS, analyse
from .loading import load_trial
from .manifest import CSV_FIELDS, STUDY_FIELDS, SUBJECT_FIELDS, TRIAL_FIELDS, read_manifest
from .model import MIN_TRIALS, Study, Subject, Trial
from .writing import jsonable, write_outputs

__all__ = ["NMF_DEFAULTS", "analyse", "load_trial", "CSV_FIELDS", "STUDY_FIELDS", "SUBJECT_FIELDS",
           "TRIAL_FIELDS", "read_manifest", "MIN_TRIALS", "Study", "Subject", "Trial", "jsonable",
           "write_outputs"]
