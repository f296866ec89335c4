"""The batch's index DIR/batch.json, input hashing, trial names and resume (bpy-free).

batch.json: ``{"format": "synergist-batch", "version": 1, "settings": {...}, "trials": [...]}``;
a trial record: ``name`` (its folder under DIR), ``status`` (``done``, ``failed`` with the
one-line ``error``, ``skipped``: already done with the same key, ``not run``: cancelled before it
ran), ``inputs`` (``[{"path", "sha256"}]``), ``subject`` / ``condition`` / ``height_m`` /
``mass_kg`` / ``hand_marker`` (from a study manifest), ``steps`` (the argv of each verb),
``seed``, ``key`` (SHA-256 of the inputs' hashes, the steps and the seed), ``files`` (what the
verbs wrote, relative to the trial folder), ``wall_s`` (s), ``cpu_s`` (CPU s of the worker
process over the task), ``worker``, ``finished`` (UTC).
The file is always replaced whole (temporary name, then rename).
"""

import hashlib
import json
import os
import re
import tempfile
from pathlib import Path

from ..errors import SynergistError

FORMAT = "synergist-batch"
VERSION = 1
INDEX = "batch.json"
PARTIAL = ".partial"  # DIR/.partial/<trial>.<id>/: a trial being written; renamed when complete


def sha256_file(path, chunk=1 << 20):
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def trial_key(input_hashes, steps, seed):
    """The resume key: SHA-256 of the inputs' hashes, each step's argv (without the trial's own
    paths) and the seed."""
    doc = json.dumps({"inputs": list(input_hashes), "steps": [list(s) for s in steps], "seed": seed},
                     sort_keys=True)
    return hashlib.sha256(doc.encode()).hexdigest()


def trial_names(paths):
    """A folder name per input file: its stem, made unique by its parent folders' names (then
    a number), characters outside ``[A-Za-z0-9._-]`` as ``_``."""
    def clean(s):
        return re.sub(r"[^A-Za-z0-9._-]", "_", s) or "trial"

    paths = [Path(p) for p in paths]
    names = [clean(p.stem) for p in paths]
    depth = 1
    while len(set(names)) < len(names) and depth < 4:
        dup = {n for n in names if names.count(n) > 1}
        names = [clean("_".join(p.parts[-1 - depth:-1] + (p.stem,))) if n in dup else n
                 for n, p in zip(names, paths)]
        depth += 1
    seen = {}
    out = []
    for n in names:
        k = seen.get(n, 0)
        seen[n] = k + 1
        out.append(n if k == 0 else f"{n}_{k + 1}")
    return out


def write_json_atomic(path, doc):
    """Write ``doc`` as JSON to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(doc, f, indent=1)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_index(path):
    """batch.json -> dict (``trials`` a list of records); a missing file -> None; a file that is
    not a batch index is a one-line error naming it."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SynergistError(f"{path}: not a readable batch index ({' '.join(str(exc).split())})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("trials"), list):
        raise SynergistError(f"{path}: not a Synergist batch index (no \"format\": \"{FORMAT}\" with trials)")
    return doc


def is_complete(out_dir, record, key):
    """Whether ``record`` (a previous run's) is a complete result for ``key``: done or skipped,
    the same key, and its folder holds every file it listed."""
    if not record or record.get("status") not in ("done", "skipped") or record.get("key") != key:
        return False
    folder = Path(out_dir) / record["name"]
    files = record.get("files") or []
    return folder.is_dir() and bool(files) and all((folder / f).is_file() for f in files)


def list_files(folder):
    """Every file under ``folder``, relative, sorted (POSIX separators)."""
    folder = Path(folder)
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
