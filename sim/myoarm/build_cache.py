"""Compiled MyoArm builds kept on disk between sessions (bpy-free).

Loading myo-sim's XML, editing and compiling one build takes about 2.5-3.5 s; MuJoCo's binary
model file of the result loads in about 10 ms and is the same model bit for bit (every array,
``opt``, names: ``tests/core/test_myoarm_build_cache.py``). So :func:`load` / :func:`save` keep
each build (``spec.build``'s model and its ``removed`` record) in :func:`folder`: the folder
:func:`set_folder` chose (Blender: the extension's user folder), else ``SYNERGIST_CACHE_DIR``,
else the user's cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``, ``%LOCALAPPDATA%`` on
Windows, ``~/Library/Caches`` on macOS) + ``synergist/myoarm``; never the extension's own
folder. ``SYNERGIST_CACHE_DIR=off`` turns it off.

A file's name is a hash of the build's options, the mujoco and myo-sim versions and the source
of this package's build code (``sim/myoarm/*.py``): an edited build, an upgrade or other
options compile afresh. Files are written whole under a temporary name and then renamed (two
processes building at once cannot leave half a file), at most :data:`KEEP` are kept (the least
recently used go), and a file that does not load is ignored (the build compiles) and replaced.
"""

import hashlib
import json
import os
import sys
import tempfile
from importlib import metadata
from pathlib import Path

import mujoco

KEEP = 12  # build files kept (each about 10 MB: the bone meshes travel with the model)
_FOLDER = [None]  # set_folder's choice
_CODE = []        # the hash of the build code, computed once


def set_folder(path):
    """Keep the builds in ``path`` (None: back to the default, see the module doc)."""
    _FOLDER[0] = None if path is None else Path(path)


def folder():
    """The folder the builds are kept in, or None when the disk cache is off."""
    env = os.environ.get("SYNERGIST_CACHE_DIR", "")
    if env.strip().lower() in ("off", "0", "none", "false"):  # off wins, also over set_folder (Blender)
        return None
    if _FOLDER[0] is not None:
        return _FOLDER[0]
    if env:
        return Path(env).expanduser() / "myoarm"
    if sys.platform.startswith("win"):
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "synergist" / "myoarm"


def _code_hash():
    if not _CODE:
        h = hashlib.sha256()
        for p in sorted(Path(__file__).parent.glob("*.py")):
            h.update(p.name.encode() + b"\0" + p.read_bytes())
        _CODE.append(h.hexdigest())
    return _CODE[0]


def _version(dist):
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "?"


def name(key):
    """The file stem of the build with cache ``key`` (spec.build's: options and prune)."""
    h = hashlib.sha256(repr((key, mujoco.__version__, _version("myo-sim"), _code_hash())).encode())
    return h.hexdigest()[:24]


def load(key):
    """(model, removed) of ``key`` from the disk cache, or None (off, absent or unreadable)."""
    d = folder()
    if d is None:
        return None
    stem = d / name(key)
    try:
        removed = json.loads(stem.with_suffix(".json").read_text())
        model = mujoco.MjModel.from_binary_path(str(stem.with_suffix(".mjb")))
        os.utime(stem.with_suffix(".mjb"))  # recently used: kept longest
    except Exception:  # noqa: BLE001 - absent, half-written or another format: compile instead
        return None
    return model, removed


def save(key, model, removed):
    """Write the build of ``key`` (quietly nothing where the folder cannot be written)."""
    d = folder()
    if d is None:
        return
    stem = name(key)
    try:
        d.mkdir(parents=True, exist_ok=True)
        for suffix, write in ((".json", lambda p: Path(p).write_text(json.dumps(removed))),
                              (".mjb", lambda p: mujoco.mj_saveModel(model, p, None))):
            fd, tmp = tempfile.mkstemp(prefix=stem, suffix=suffix + ".part", dir=d)
            os.close(fd)
            try:
                write(tmp)
                os.replace(tmp, d / (stem + suffix))
            finally:
                if os.path.exists(tmp):
                    os.remove(tmp)
        _trim(d)
    except (OSError, ValueError):
        pass


def _trim(d):
    files = sorted(d.glob("*.mjb"), key=lambda p: p.stat().st_mtime, reverse=True)
    for p in files[KEEP:]:
        for q in (p, p.with_suffix(".json")):
            try:
                q.unlink()
            except OSError:
                pass
