"""Writing a study result: study.json and the PNG figures (bpy-free)."""

import json
from pathlib import Path

import numpy as np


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
    from .. import plots

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    if figures:
        paths = plots.write_figures(plots.study_figures(result), out)
    result = dict(result, figures={k: Path(p).name for k, p in paths.items()})
    (out / "study.json").write_text(json.dumps(result, indent=1))
    paths["study.json"] = str(out / "study.json")
    return paths
