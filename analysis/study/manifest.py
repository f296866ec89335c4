"""Study manifests (CSV or TOML) -> an unloaded :class:`Study` (bpy-free); format in :func:`read_manifest`."""

import csv
import os
import re
from pathlib import Path

from ...errors import SynergistError
from .. import bounded_input as B
from .model import Study, Trial

MAX_TRIALS = B.MAX_ROWS  # rows of a manifest, refused before they are parsed
MAX_SUBJECTS = 1000
MAX_CONDITIONS = 1000

SUBJECT_FIELDS = ("name", "height_m", "mass_kg", "hand_marker", "channels")
TRIAL_FIELDS = ("file", "subject", "condition", "name")
CSV_FIELDS = ("file", "subject", "condition", "height_m", "mass_kg", "hand_marker", "channels", "name")
STUDY_FIELDS = ("name", "conditions", "muscles", "hand_marker", "channels", "subsets", "lowpass_hz")


def read_manifest(path):
    """Parse a study manifest (``.csv`` or ``.toml``) into an unloaded :class:`Study`.

    CSV: a header row, then one row per trial; ``#`` lines are comments. Columns: file,
    subject, condition, height_m (required); mass_kg, hand_marker (default RHAND), name, and
    channels as ``Muscle=Label;Muscle=Label`` (default: analog channels named like the
    muscles; the first row's muscles set the study's muscles).

    TOML::

        [study]
        conditions = ["2m", "4m", "7m"]       # optional order
        muscles = ["DeltA", "DeltP", "Bic"]   # required
        hand_marker = "RCAR"                  # default RHAND
        channels = { DeltA = "Delt_ant.EMG1" } # muscle -> analog label (default same name)
        subsets = { Set2 = ["DeltA", "Bic"] }  # muscle subsets compared with the full set
        [[subject]]
        name = "S01"
        height_m = 1.78
        mass_kg = 72.0                         # hand_marker, channels may override the study's
        [[trial]]
        file = "S01/throw_2m_01.c3d"           # relative to the manifest
        subject = "S01"
        condition = "2m"

    The file is UTF-8 (a byte-order mark is accepted). Every error is one line naming the
    manifest and its line: bytes that are not UTF-8, TOML syntax, a missing file, an unknown
    field, a value of the wrong type (names, conditions, files and labels are strings, muscles
    a list of strings), a number given as a string (``height_m = "1.7"``) or outside its
    physical range (height_m 0.5-2.5 m, mass_kg 20-250 kg, lowpass_hz 0.1-1000 Hz), more than
    100,000 trials (counted before parsing), 1,000 subjects or conditions, or 16 MiB, an unknown
    subject, a trial listed twice (the same file, or the same trial name for one subject), a
    condition with fewer than 2 trials of a subject.
    """
    path = Path(path)
    if not path.is_file():
        raise SynergistError(f"{path}: no such manifest file")
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".toml"):
        raise SynergistError(f"{path}: unknown manifest type {suffix!r} (use .csv or .toml)")
    text = _read_text(path)
    _check_rows(path, text, suffix)
    study = _read_csv(path, text) if suffix == ".csv" else _read_toml(path, text)
    study.source = str(path)
    study.validate(str(path))
    if not study.muscles:  # no channel mapping: the first file's analog channel labels
        from .. import recordings

        first = study.subjects[0].trials[0]
        try:
            rec = recordings.load(first.file)
        except SynergistError as exc:
            raise SynergistError(f"{path} line {first.line}: {exc}") from None
        study.muscles = [lab.strip() for lab in rec.analog_labels]
    return study


def _read_text(path):
    """The manifest's text: at most 16 MiB, UTF-8, a leading byte-order mark dropped; bad bytes
    name their line (``analysis.bounded_input``)."""
    return B.read_text(path, "manifest", B.MANIFEST_BYTES)


def _check_rows(path, text, suffix):
    """At most :data:`MAX_TRIALS` trials (and subjects), counted on the text before parsing."""
    if suffix == ".csv":
        rows = text.count("\n") + 1
    else:
        rows = max(len(re.findall(r"^\s*\[\[\s*(?:trial|subject)\s*\]\]", text, flags=re.M)),
                   text.count("{"))
    if rows > MAX_TRIALS + 1:
        raise SynergistError(f"{path}: the manifest has more than {MAX_TRIALS} rows (trials); split the study")


def _counts(study, where):
    if len(study.subjects) > MAX_SUBJECTS:
        raise SynergistError(f"{where}: more than {MAX_SUBJECTS} subjects")
    if len(study.conditions) > MAX_CONDITIONS:
        raise SynergistError(f"{where}: more than {MAX_CONDITIONS} conditions")


def _string(value, where, what, empty=False):
    if not isinstance(value, str) or (not empty and not value.strip()):
        raise SynergistError(f"{where}: {what} {value!r} is not a {'' if empty else 'non-empty '}string")
    return value.strip()


def _strings(value, where, what):
    if not isinstance(value, list) or not all(isinstance(v, str) and v.strip() for v in value):
        raise SynergistError(f"{where}: {what} {value!r} is not a list of non-empty strings")
    if len(set(value)) != len(value):
        raise SynergistError(f"{where}: {what} {value!r} names an entry twice")
    return [v.strip() for v in value]


def _mapping(value, where, what):
    if not isinstance(value, dict) or not all(isinstance(k, str) and isinstance(v, str) and v.strip()
                                              for k, v in value.items()):
        raise SynergistError(f"{where}: {what} {value!r} is not a table of muscle = \"label\" strings")
    return {k: v.strip() for k, v in value.items()}


def _parse_channels(text, where):
    out = {}
    for item in filter(None, (p.strip() for p in str(text).split(";"))):
        if "=" not in item:
            raise SynergistError(f"{where}: channel mapping {item!r} is not Muscle=Label")
        muscle, label = (p.strip() for p in item.split("=", 1))
        out[muscle] = label
    return out


def _check_file(base, rel, where, seen=None):
    """The trial file's path (it must exist); ``seen`` (abspath -> line) refuses a file listed
    twice at its second row, before the rest of a long manifest is read."""
    p = os.path.join(str(base), rel)  # an absolute ``rel`` stays itself
    if not os.path.isfile(p):
        raise SynergistError(f"{where}: file {rel!r} does not exist")
    if seen is not None:
        key = os.path.abspath(p)
        if key in seen:
            raise SynergistError(f"{where}: trial file {Path(rel).name!r} is already listed on line {seen[key]} "
                                 "(each trial once)")
        seen[key] = where.rsplit(" line ", 1)[-1]
    return p


def _read_csv(path, text):
    base = path.parent
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise SynergistError(f"{path} line 1: empty manifest (expected a header row: {', '.join(CSV_FIELDS[:4])})")
    reader, rows = csv.reader([ln for _, ln in lines]), []
    try:
        rows.extend(reader)
    except csv.Error as exc:  # e.g. a quoted field longer than the csv module's limit
        at = lines[min(max(reader.line_num, 1), len(lines)) - 1][0]
        raise SynergistError(f"{path} line {at}: not a valid CSV manifest ({' '.join(str(exc).split())})") from None
    header_line, header = lines[0][0], [h.strip() for h in rows[0]]
    for h in header:
        if h not in CSV_FIELDS:
            raise SynergistError(f"{path} line {header_line}: unknown field {h!r} "
                                 f"(expected {', '.join(CSV_FIELDS)})")
    if len(set(header)) != len(header):
        raise SynergistError(f"{path} line {header_line}: a column appears twice in the header")
    for need in ("file", "subject", "condition", "height_m"):
        if need not in header:
            raise SynergistError(f"{path} line {header_line}: missing column {need!r}")
    study = Study(muscles=[], name=path.stem)
    seen = {}
    for (lineno, _), row in zip(lines[1:], rows[1:]):
        where = f"{path} line {lineno}"
        if len(row) != len(header):
            raise SynergistError(f"{where}: {len(row)} fields, the header has {len(header)}")
        rec = {h: v.strip() for h, v in zip(header, row)}
        for h, v in rec.items():
            if len(v) > B.MAX_STRING_CHARS:
                raise SynergistError(f"{where}: {h} is {len(v)} characters long (at most {B.MAX_STRING_CHARS})")
        for need in ("file", "subject", "condition"):
            if not rec[need]:
                raise SynergistError(f"{where}: empty {need}")
        channels = _parse_channels(rec.get("channels", ""), where) or None
        if not study.muscles:
            study.muscles = list(channels) if channels else []
        s = study.subject(rec["subject"])
        height = B.number_text(rec["height_m"], f"{where}: height_m", kind="height_m")
        mass = B.number_text(rec["mass_kg"], f"{where}: mass_kg", kind="mass_kg") if rec.get("mass_kg") else None
        if s is None:
            s = study.add_subject(rec["subject"], height, mass, hand_marker=rec.get("hand_marker") or "RHAND",
                                  channels=channels, line=lineno)
        else:
            if abs(s.height_m - height) > 1e-9:
                raise SynergistError(f"{where}: subject {s.name} height {height} m differs from "
                                     f"{s.height_m} m on line {s.line}")
            if mass is not None and s.mass_kg is not None and abs(s.mass_kg - mass) > 1e-9:
                raise SynergistError(f"{where}: subject {s.name} mass {mass} kg differs from "
                                     f"{s.mass_kg} kg on line {s.line}")
        file = _check_file(base, rec["file"], where, seen)
        name = rec.get("name") or Path(rec["file"]).stem
        study.add_trial(s.name, Trial(name=name, condition=rec["condition"], file=file, line=lineno))
        _counts(study, where)
    if not study.subjects:
        raise SynergistError(f"{path} line {header_line}: no trials after the header")
    return study


def _table_lines(text, header, array=True):
    """Line numbers (1-based) of each ``[[header]]`` (or ``[header]``) table and of the keys
    inside it: a list of {"line": n, "keys": {key: n}}."""
    out = []
    current = None
    want = f"[[{header}]]" if array else f"[{header}]"
    for i, ln in enumerate(text.splitlines(), start=1):
        s = ln.strip()
        if s.startswith("["):
            current = {"line": i, "keys": {}} if s.split("#")[0].replace(" ", "") == want else None
            if current is not None:
                out.append(current)
        elif current is not None:
            m = re.match(r"([A-Za-z0-9_\-]+)\s*=", s)
            if m:
                current["keys"].setdefault(m.group(1), i)
    return out


def _read_toml(path, text):
    doc = B.parse(text, str(path), "manifest", "toml", max_items=10 * MAX_TRIALS, finite=False)
    base = path.parent
    for key in doc:
        if key not in ("study", "subject", "trial"):
            raise SynergistError(f"{path} line {_key_line(text, key)}: unknown table {key!r} "
                                 "(expected [study], [[subject]], [[trial]])")
    head = doc.get("study", {})
    study_info = (_table_lines(text, "study", array=False) or [{"line": _key_line(text, "study"), "keys": {}}])[0]
    if not isinstance(head, dict):
        raise SynergistError(f"{path} line {_key_line(text, 'study')}: study must be a table [study]")

    def at(key):
        return f"{path} line {study_info['keys'].get(key, study_info['line'])}"

    for key in head:
        if key not in STUDY_FIELDS:
            raise SynergistError(f"{at(key)}: unknown study field {key!r} (expected {', '.join(STUDY_FIELDS)})")
    if not head.get("muscles"):
        raise SynergistError(f"{at('muscles')}: [study] needs muscles = [...]")
    muscles = _strings(head["muscles"], at("muscles"), "muscles")
    conditions = _strings(head.get("conditions", []), at("conditions"), "conditions")
    subsets = head.get("subsets", {})
    if not isinstance(subsets, dict):
        raise SynergistError(f"{at('subsets')}: subsets {subsets!r} is not a table of muscle lists")
    subsets = {k: _strings(v, at("subsets"), f"subset {k}") for k, v in subsets.items()}
    lowpass = B.number(head.get("lowpass_hz", 6.0), f"{at('lowpass_hz')}: lowpass_hz", kind="lowpass_hz")
    hand = _string(head.get("hand_marker", "RHAND"), at("hand_marker"), "hand_marker")
    channels = _mapping(head["channels"], at("channels"), "channels") if "channels" in head else None
    study = Study(muscles=muscles, conditions=conditions,
                  name=_string(head.get("name", path.stem), at("name"), "name"), subsets=subsets,
                  lowpass_hz=lowpass)
    for table, need, fields in (("subject", ("name", "height_m"), SUBJECT_FIELDS),
                                ("trial", ("file", "subject", "condition"), TRIAL_FIELDS)):
        records = doc.get(table, [])
        if not isinstance(records, list) or not all(isinstance(r, dict) for r in records):
            raise SynergistError(f"{path} line {_key_line(text, table)}: {table} must be tables [[{table}]]")
        if len(records) > MAX_TRIALS:
            raise SynergistError(f"{path}: more than {MAX_TRIALS} {table} tables; split the study")
        lines = _table_lines(text, table)
        for k, rec in enumerate(records):
            info = lines[k] if k < len(lines) else {"line": _key_line(text, table), "keys": {}}

            def where(key=None, info=info):
                return f"{path} line {info['keys'].get(key, info['line'])}"

            for key in rec:
                if key not in fields:
                    raise SynergistError(f"{where(key)}: unknown {table} field {key!r} (expected {', '.join(fields)})")
            for key in need:
                if key not in rec:
                    raise SynergistError(f"{where()}: {table} without {key}")
            if table == "subject":
                name = _string(rec["name"], where("name"), "subject name")
                if study.subject(name) is not None:
                    raise SynergistError(f"{where()}: subject {name!r} is defined twice")
                study.add_subject(
                    name, B.number(rec["height_m"], f"{where('height_m')}: height_m", kind="height_m"),
                    B.number(rec["mass_kg"], f"{where('mass_kg')}: mass_kg", kind="mass_kg") if "mass_kg" in rec else None,
                    hand_marker=_string(rec.get("hand_marker", hand), where("hand_marker"), "hand_marker"),
                    channels=_mapping(rec["channels"], where("channels"), "channels") if "channels" in rec
                    else channels, line=info["line"])
            else:
                subject = _string(rec["subject"], where("subject"), "subject")
                if study.subject(subject) is None:
                    raise SynergistError(f"{where()}: trial of unknown subject {subject!r}")
                rel = _string(rec["file"], where("file"), "file")
                file = _check_file(base, rel, where("file"))
                condition = _string(rec["condition"], where("condition"), "condition")
                name = _string(rec.get("name", Path(rel).stem), where("name"), "trial name")
                study.add_trial(subject, Trial(name=name, condition=condition, file=file, line=info["line"]))
            _counts(study, where())
    return study


def _key_line(text, key):
    for i, ln in enumerate(text.splitlines(), start=1):
        s = ln.strip()
        if re.match(rf"(\[+\s*)?{re.escape(key)}\b", s):
            return i
    return 1
