"""Nothing the user made is lost: backup Actions of curves before Synergist replaces them.

Every operation that replaces curves (Optimise, re-extraction, Reduce Keys, Constant Weights,
Adapt's re-simulation of the sim Action, and Restore itself) first calls :func:`stash`: the
Action is copied whole into a new backup Action, with a fake user so it survives saving,
named "<action> | <operation> <YYYY-MM-DD HH:MM:SS>" and marked with :data:`BACKUP_KEY`
(``{"of", "operation", "time", "seq", "id_type", "name", "digest"}``). The newest backups come
first (:func:`backups`, ordered by ``seq``, a counter that only grows). Each backed-up Action
keeps at most :func:`limit` backups (add-on preference ``backup_limit``, default 10); older ones
are removed, and only a backup that is still exactly what Synergist wrote (:func:`pristine`: its
recorded name and a digest of its F-curves) is ever removed. A copy of a backup (Blender's
duplicate keeps the record, under another name) is the user's own Action, not a backup; a
backup the user edited or renamed is never removed. Every removal is said in one line
(:data:`last_pruned`, the operators' report and the console), with how to keep a backup.

:func:`restore` copies a backup's F-curves back into the Action it was taken from, exactly
(keys, handles, every enum, extrapolation, modifiers), after stashing the current curves.
"""

import time

import bpy

from ..bridge import fcurves
from ...errors import SynergistError

BACKUP_KEY = "synergist_backup"  # on a backup Action: dict of, operation, time, seq, id_type
DEFAULT_LIMIT = 10
_NAME_BYTES = 63  # Blender 4.2-4.5 ID names (5.0 allows more)


def limit(context=None):
    """Backups kept per Action: the add-on preference, or :data:`DEFAULT_LIMIT` when the
    extension is not enabled as an add-on (headless tests)."""
    from ..props import preferences

    prefs = preferences.get(context)
    return int(getattr(prefs, "backup_limit", DEFAULT_LIMIT)) if prefs is not None else DEFAULT_LIMIT


last_pruned = []  # the backup names the last stash removed (for the operator's report)


def is_backup(action):
    """A Synergist backup: it carries :data:`BACKUP_KEY` under the name it was made with (a copy
    of a backup, named ``... .001`` by Blender, is the user's own Action)."""
    if action is None or BACKUP_KEY not in action.keys():
        return False
    name = action[BACKUP_KEY].get("name")
    return name is None or name == action.name


def digest(action, id_type="OBJECT"):
    """A hash of ``action``'s F-curves (paths, indices, every key attribute, modifiers)."""
    import hashlib

    h = hashlib.sha256()
    for fc in sorted(fcurves.all_fcurves(action, _Owner(id_type)), key=lambda f: (f.data_path, f.array_index)):
        c = fcurves.read_curve(fc)
        h.update(f"{fc.data_path}[{fc.array_index}]".encode())
        for k, v in sorted(vars(c).items()):
            h.update(k.encode())
            h.update(v.tobytes() if hasattr(v, "tobytes") else repr(v).encode())
    return h.hexdigest()


def pristine(action):
    """Whether backup ``action`` is still exactly what Synergist wrote (its name and digest as
    recorded); only such a backup may be pruned. Backups from before the record: pristine."""
    if not is_backup(action):
        return False
    rec = action[BACKUP_KEY]
    want = rec.get("digest")
    return want is None or digest(action, rec.get("id_type", "OBJECT")) == want


def info(action):
    """The backup's record as a plain dict (of, operation, time, seq, id_type)."""
    d = action.get(BACKUP_KEY)
    if d is None:
        raise SynergistError(f"Action {action.name}: is not a Synergist backup")
    return {k: d[k] for k in d.keys()}


def backups(of=None):
    """Backup Actions, newest first; only those of the Action named ``of`` when given."""
    out = [a for a in bpy.data.actions if is_backup(a) and (of is None or a[BACKUP_KEY]["of"] == of)]
    return sorted(out, key=lambda a: -int(a[BACKUP_KEY]["seq"]))


def _name(of, operation, stamp):
    tail = f" | {operation} {stamp}"
    head = of
    while len((head + tail).encode()) > _NAME_BYTES and head:
        head = head[:-1]
    return head + tail


def stash(action, operation, id_type="OBJECT", keep=None, context=None):
    """Copy ``action`` into a new backup Action (fake user) before ``operation`` replaces its
    curves; then trim the backups of ``action`` to :func:`limit` (never one in ``keep``).
    Returns the backup Action."""
    if action is None:
        raise SynergistError(f"{operation}: no Action to back up")
    if is_backup(action):
        raise SynergistError(f"Action {action.name}: is a backup itself; restore it instead of editing it")
    seq = 1 + max((int(a[BACKUP_KEY]["seq"]) for a in bpy.data.actions if is_backup(a)), default=0)
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    backup = action.copy()
    for key in list(backup.keys()):  # not a trial / sim Action of its own
        if key.startswith("synergist"):
            del backup[key]
    backup.name = _name(action.name, operation, stamp)
    backup[BACKUP_KEY] = {"of": action.name, "operation": operation, "time": stamp, "seq": seq,
                          "id_type": id_type, "name": backup.name, "digest": digest(backup, id_type)}
    backup.use_fake_user = True
    n = limit(context)
    last_pruned[:] = prune(action.name, n, keep=tuple(keep or ()) + (backup.name,))
    if last_pruned:
        print(f"Synergist: {prune_notice(action.name, last_pruned, n)}")
    return backup


def prune_notice(of, removed, count):
    """The one line that says which backups a stash removed and how to keep one."""
    shown = ", ".join(removed[:3]) + (f" and {len(removed) - 3} more" if len(removed) > 3 else "")
    return (f"removed {len(removed)} older backup(s) of {of} ({shown}): {count} are kept per Action "
            "(Preferences > Add-ons > Synergist > Backups kept); duplicate or edit a backup to keep it for good")


def prune(of, count, keep=()):
    """Remove the backups of the Action named ``of`` beyond the newest ``count``
    (Synergist backups only; the names in ``keep`` stay). Returns the removed names."""
    removed = []
    for a in backups(of)[max(int(count), 1):]:
        if a.name in keep or not pristine(a):  # a backup the user edited or renamed is theirs
            continue
        removed.append(a.name)
        bpy.data.actions.remove(a)
    return removed


class _Owner:
    """Stands for the ID whose slot holds the curves (4.4+ slots are per ID type)."""

    def __init__(self, id_type):
        self.id_type, self.name = id_type, "Synergist"


def restore(backup, id_data=None, context=None):
    """Copy the F-curves of ``backup`` into the Action it was taken from, exactly; the
    current curves are stashed first (operation "Restore"). The target Action is made again
    from the backup when it was deleted. Returns (target Action, stash of the replaced curves
    or None)."""
    meta = info(backup)
    owner = id_data if id_data is not None else _Owner(meta.get("id_type", "OBJECT"))
    target = bpy.data.actions.get(meta["of"])
    if target is None or is_backup(target):
        target = backup.copy()
        if BACKUP_KEY in target.keys():
            del target[BACKUP_KEY]
        target.name = meta["of"]
        target.use_fake_user = True
        return target, None
    saved = stash(target, "Restore", meta.get("id_type", "OBJECT"), keep=(backup.name,), context=context)
    src = {(fc.data_path, fc.array_index): fc for fc in fcurves.all_fcurves(backup, owner)}
    for fc in list(fcurves.all_fcurves(target, owner)):
        if (fc.data_path, fc.array_index) not in src:
            fcurves.remove(target, fc, owner)
    for (path, index), fc in src.items():
        dst = fcurves.ensure(target, path, index, group=fc.group.name if fc.group else None, id_data=owner)
        lock = fc.lock
        dst.lock = False
        fcurves.copy_keys(fc, dst)
        dst.lock = lock
    return target, saved


def items(of=None):
    """(identifier, label, description) of every backup, newest first (for an EnumProperty)."""
    out = []
    for a in backups(of):
        m = a[BACKUP_KEY]
        out.append((a.name, a.name, f"{m['operation']} of {m['of']} at {m['time']} (backup {m['seq']})"))
    return out
