"""The EMG recordings and channel lists of ``scene.synergist`` (headless helpers).

:func:`add_recordings` adds one row per file (trial name from the file name, condition from
the name when it holds one, e.g. ``throw_4m_02`` -> ``4m``, else the given one) and merges the
files' analog channel labels into the channel list, each pre-filled with a muscle name from
``analysis.channels`` label heuristics (``Delt_ant.EMG1`` -> DeltA). The channels included at
first are the CLI's default choice (``analysis.emg_channels.default_choice``: channels that look
like EMG by label, description and unit); the others, and all-zero channels, start excluded.
Labels are matched by name, never by position.
"""

import os
import re

import numpy as np

from ...errors import SynergistError
from ..props import settings

_CONDITION = re.compile(r"(?:^|[_\-\s])(\d+(?:[.,]\d+)?\s?(?:m|cm|km|kg|deg|pct))(?=$|[_\-\s.])", re.IGNORECASE)


def guess_condition(name):
    """A condition label found in a trial name (e.g. '4m'), or ''."""
    m = _CONDITION.search(name)
    return m.group(1).replace(" ", "") if m else ""


def load_files(filepaths, progress=lambda f, m="": None):
    """dict path -> analysis.recordings.Recording (no bpy: may run in a worker thread).

    ``progress`` is also called within a file, after each block of at most 4 MiB, so a job's
    progress that raises errors.Cancelled (Esc) stops the read within a fraction of a second."""
    from ...analysis import recordings

    out = {}
    n = max(1, len(filepaths))
    for k, path in enumerate(filepaths):
        name = os.path.basename(path)
        progress(k / n, name)
        out[os.path.abspath(path)] = recordings.load(os.path.abspath(path),
                                                     progress=lambda f, k=k, name=name: progress((k + f) / n, name))
    return out


def add_recordings(context, filepaths, condition="", subject="S01", loaded=None):
    """Add files to the recordings list and their channels to the channel list.

    ``loaded``: :func:`load_files` of the paths when already read. Returns the number of
    recordings added. Files already listed are skipped.
    """
    from ...analysis import channels as labels_core
    from ...analysis import emg_channels, recordings
    from .mocap import trial_name

    s = settings(context).extract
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
        try:
            emg = set(emg_channels.default_choice(rec).labels)
        except SynergistError:  # nothing looks like EMG: list every channel, none ticked
            emg = set()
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
            ch.include = label in emg and ch.rms_v > 0
            known[label] = ch
    return added


def clear(context):
    s = settings(context).extract
    s.recordings.clear()
    s.channels.clear()
    s.recording_index = s.channel_index = 0


def toggle_channels(context, include):
    """Include every channel that looks like EMG by its label (``analysis.emg_channels``, as the
    default choice) and is not dead (``include``), or none."""
    from ...analysis import emg_channels

    for ch in settings(context).extract.channels:
        ch.include = include and emg_channels.classify(ch.label).kind == "emg" and ch.rms_v > 0
