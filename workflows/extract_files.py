"""Extract synergies from recording files into ``synergies.json`` (bpy-free).

:func:`extract_files` is the ``synergist extract`` verb's work: load the trials
(``analysis.pipeline.load_trials``), run the EMG chain and the NMF sweep
(``analysis.pipeline.extract``), collect the warnings and write DIR/synergies.json
(muscles, n_synergies, W muscles x N, r2 and vaf curves over N, rule, settings, trials with
their C, seconds, seed, warnings, inputs).
"""

import json
import warnings
from pathlib import Path

from ..errors import SynergistError


def extract_files(inputs, out, *, channels=None, muscles=None, condition=None, subject=None,
                processed=False, n="auto", n_max=None, rule="slope", threshold=None, restarts=20,
                seed=0, rate=100.0, time_samples=None, normalise="peak", window=None, events=None,
                log=print):
    """The verb's work as a function; returns (path of synergies.json, Extraction)."""
    from ..analysis import emg, pipeline

    if restarts < 1:
        raise SynergistError(f"--restarts {restarts}: must be at least 1")
    for p in inputs:
        if not Path(p).is_file():
            raise SynergistError(f"{p}: no such file")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trials, excluded = pipeline.load_trials(
            [str(p) for p in inputs], channels=channels, muscles=muscles, condition=condition,
            subject=subject, window=window, events=events)
        settings = emg.Settings(processed=processed, rate_hz=rate, time_samples=time_samples,
                                normalise=None if normalise in (None, "none") else normalise)
        res = pipeline.extract(trials, settings, n=n, rule=rule, n_max=n_max, restarts=restarts,
                               seed=seed, threshold=threshold, excluded=excluded)
    notes = sorted({str(w.message) for w in caught})
    for msg in notes:
        log(f"warning: {msg}")
    data = res.to_json()
    data["warnings"] = notes
    data["inputs"] = [str(p) for p in inputs]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "synergies.json"
    path.write_text(json.dumps(data, indent=1))
    return path, res
