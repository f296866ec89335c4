"""The EMG recordings and channel lists of ``scene.synergist`` (headless helpers).

:func:`add_recordings` adds one row per file (trial name from the file name, condition from
the name when it holds one, e.g. ``throw_4m_02`` -> ``4m``, else the given one) and merges the
files' analog channel labels into the channel list, each pre-filled with a muscle name from
``analysis.channels`` label heuristics (``Delt_ant.EMG1`` -> DeltA). Channels naming no known
muscle, and all-zero channels, start excluded. Labels are matched by name, never by position.
"""

import os
import re

import numpy as np

from ..errors import SynergistError

_CONDITION = re.compile(r"(?:^|[_\-\s])(\d+(?:[.,]\d+)?\s?(?:m|cm|km|kg|deg|pct))(?=$|[_\-\s.])", re.IGNORECASE)


def guess_condition(name):
    """A condition label found in a trial name (e.g. '4m'), or ''."""
    m = _CONDITION.search(name)
    return m.group(1).replace(" ", "") if m else ""


def load_files(filepaths, progress=lambda f, m="": None):
    """dict path -> analysis.recordings.Recording (no bpy: may run in a worker thread)."""
    from ..analysis import recordings

    out = {}
    for k, path in enumerate(filepaths):
        progress(k / max(1, len(filepaths)), os.path.basename(path))
        out[os.path.abspath(path)] = recordings.load(os.path.abspath(path))
    return out


def add_recordings(context, filepaths, condition="", subject="S01", loaded=None):
    """Add files to the recordings list and their channels to the channel list.

    ``loaded``: :func:`load_files` of the paths when already read. Returns the number of
    recordings added. Files already listed are skipped.
    """
    from ..analysis import channels as labels_core
    from ..analysis import recordings
    from .mocap_import import trial_name

    s = context.scene.synergist
    listed = {os.path.abspath(r.filepath) for r in s.recordings}
    known = {ch.label: ch for ch in s.channels}
    added = 0
    for path in filepaths:
        path = os.path.abspath(path)
        if path in listed:
            continue
        rec = loaded[path] if loaded and path in loaded else recordings.load(path)  # errors name the file
        if not len(rec.analog_labels):
            raise SynergistError(f"{path}: no analog (EMG) channels")
        row = s.recordings.add()
        row.filepath = path
        row.trial = trial_name(path)
        row.condition = guess_condition(row.trial) or condition
        row.subject = subject or "S01"
        row.include = True
        listed.add(path)
        added += 1
        for k, label in enumerate(rec.analog_labels):
            label = label.strip()
            if label in known:
                continue
            ch = s.channels.add()
            ch.label = label
            muscle = labels_core.muscle_for(label)
            ch.muscle = muscle or labels_core.stem(label)
            x = rec.analog[k]
            ch.rms_v = float(np.sqrt(np.mean(x ** 2))) if x.size else 0.0
            ch.include = muscle is not None and ch.rms_v > 0
            known[label] = ch
    return added


def clear(context):
    s = context.scene.synergist
    s.recordings.clear()
    s.channels.clear()
    s.recording_index = s.channel_index = 0
