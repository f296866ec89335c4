"""Marker sets: which recorded marker plays which anatomical role (bpy-free).

Roles (ISB, Wu et al. 2005, J Biomech 38:981-992, section 2):

- thorax: ``C7`` (7th cervical vertebra), ``IJ`` (incisura jugularis), ``PX`` (processus
  xiphoideus), ``T8`` (8th thoracic vertebra);
- each arm (``R``, ``L``): ``SHO`` (acromion / shoulder marker, from which the glenohumeral
  centre is estimated), ``EL`` / ``EM`` (lateral / medial epicondyle), ``RS`` / ``US`` (radial /
  ulnar styloid), ``HAND`` (a hand marker near the 2nd/3rd metacarpal head), optional ``HAND2``
  (5th metacarpal head) and ``CLUSTER`` (markers fixed to the upper arm, for the functional
  glenohumeral centre).

Known sets, recognised from the labels (a subject prefix such as ``Daphnee:`` or
``Skeleton_001_`` is ignored when matching and kept in the map):

- ``plug-in-gait``: Vicon Plug-in Gait upper body (C7 CLAV STRN T10, R/L SHO UPA ELB MELB FRM
  WRA WRB FIN), the set of the OpenBiomechanics pitches; CLAV stands for IJ, STRN for PX and
  T10 for T8 (the closest markers of the set);
- ``upper-limb``: the set of the shared upper-limb trial (ezc3d ``markers_analogs.c3d``): STER,
  XIPH, T1 (standing for C7), T10 (for T8), ACRO_tip, EPICl/EPICm, STYLr/STYLu, INDEX, LASTC and
  the arm cluster ARMl ARMm ARMp_up ARMp_do DELT, right arm only.

A user mapping (a dict, or a JSON or TOML file) names the labels itself::

    {"thorax": {"C7": "C7", "IJ": "CLAV", "PX": "STRN", "T8": "T10"},
     "R": {"SHO": "RSHO", "EL": "RELB", "EM": "RMELB", "RS": "RWRA", "US": "RWRB", "HAND": "RFIN"},
     "L": {...}}
"""

from pathlib import Path

from ...errors import SynergistError
from .. import bounded_input, marker_labels

THORAX_ROLES = ("C7", "IJ", "PX", "T8")
ARM_ROLES = ("SHO", "EL", "EM", "RS", "US", "HAND")
OPTIONAL_ARM_ROLES = ("HAND2", "CLUSTER")
SIDES = ("R", "L")

# name -> {"thorax": {role: [candidate labels]}, "R"/"L": {role: [candidates]}}
_PIG_ARM = {"SHO": ["{s}SHO"], "EL": ["{s}ELB"], "EM": ["{s}MELB", "{s}MEL", "{s}MEPI"],
            "RS": ["{s}WRA"], "US": ["{s}WRB"], "HAND": ["{s}FIN"], "CLUSTER": ["{s}UPA"]}
KNOWN_SETS = {
    "plug-in-gait": {
        "thorax": {"C7": ["C7"], "IJ": ["CLAV", "IJ"], "PX": ["STRN", "PX"], "T8": ["T10", "T8"]},
        "R": {k: [c.format(s="R") for c in v] for k, v in _PIG_ARM.items()},
        "L": {k: [c.format(s="L") for c in v] for k, v in _PIG_ARM.items()},
    },
    "upper-limb": {
        "thorax": {"C7": ["C7", "T1"], "IJ": ["STER", "IJ"], "PX": ["XIPH", "PX"], "T8": ["T8", "T10"]},
        "R": {"SHO": ["ACRO_tip", "CLAV_AC"], "EL": ["EPICl"], "EM": ["EPICm"], "RS": ["STYLr"],
              "US": ["STYLu"], "HAND": ["INDEX"], "HAND2": ["LASTC"],
              "CLUSTER": ["ARMl", "ARMm", "ARMp_up", "ARMp_do", "DELT"]},
    },
}


def find_label(labels, name):
    """The label of ``labels`` named ``name`` (exactly, else without its subject prefix,
    case-insensitive; :func:`analysis.marker_labels.find`), or None (absent or ambiguous)."""
    i = marker_labels.find(labels, name)
    return labels[i] if i is not None else None


def _match_group(labels, spec):
    out, missing = {}, []
    for role, cands in spec.items():
        if role == "CLUSTER":
            found = [find_label(labels, c) for c in cands]
            found = [f for f in found if f is not None]
            if found:
                out[role] = found
            continue
        hit = next((h for h in (find_label(labels, c) for c in cands) if h is not None), None)
        if hit is None:
            missing.append(role)
        else:
            out[role] = hit
    return out, missing


def recognise(labels, where="markers"):
    """The known marker set the labels follow: (name, map) with map as in the module docstring.

    Raises a one-line error listing the labels when no set fits.
    """
    best = None
    for name, spec in KNOWN_SETS.items():
        thorax, miss_t = _match_group(labels, spec["thorax"])
        if miss_t:
            best = best or (name, f"thorax marker(s) {', '.join(miss_t)} missing")
            continue
        mapping = {"thorax": thorax}
        for side in SIDES:
            if side not in spec:
                continue
            arm, miss = _match_group(labels, spec[side])
            if not [m for m in miss if m in ARM_ROLES]:
                mapping[side] = arm
        if any(s in mapping for s in SIDES):
            return name, mapping
        best = (name, "no complete arm (SHO, EL, EM, RS, US, HAND)")
    shown = ", ".join(marker_labels.bare_labels(labels))[:300]
    raise SynergistError(f"{where}: no known marker set fits these labels ({shown}); give a marker "
                         "map (JSON or TOML: thorax C7/IJ/PX/T8, R or L SHO/EL/EM/RS/US/HAND)")


def read_map(path):
    """A user marker map from a ``.json`` or ``.toml`` file (see the module docstring)."""
    path = str(path)
    suffix = Path(path).suffix.lower()
    if suffix not in (".json", ".toml"):
        raise SynergistError(f"{path}: marker map must be .json or .toml, not {suffix!r}")
    # bounded: 4 MiB, UTF-8, 16 levels, short finite numbers (analysis.bounded_input)
    doc = bounded_input.load_doc(path, "marker map", max_bytes=bounded_input.MAP_BYTES)
    return doc, path


def apply_map(labels, user, where="marker map"):
    """Check a user map against the labels; returns the map with the file's labels in it."""
    if not isinstance(user, dict):
        raise SynergistError(f"{where}: expected a table with 'thorax' and 'R' and/or 'L', got {type(user).__name__}")
    unknown = [k for k in user if k not in ("thorax", "R", "L", "name")]
    if unknown:
        raise SynergistError(f"{where}: unknown key {unknown[0]!r} (use thorax, R, L)")
    out = {}
    for group in ("thorax", "R", "L"):
        if group not in user:
            continue
        spec = user[group]
        if not isinstance(spec, dict):
            raise SynergistError(f"{where}: {group} must be a table of role = label")
        roles = THORAX_ROLES if group == "thorax" else ARM_ROLES + OPTIONAL_ARM_ROLES
        got = {}
        for role, lab in spec.items():
            if role not in roles:
                raise SynergistError(f"{where}: unknown {group} role {role!r} (choose from {', '.join(roles)})")
            names = lab if role == "CLUSTER" else [lab]
            if role == "CLUSTER" and not isinstance(lab, list):
                raise SynergistError(f"{where}: {group}.CLUSTER must be a list of labels")
            found = []
            for n in names:
                if not isinstance(n, str):
                    raise SynergistError(f"{where}: {group}.{role} = {n!r} is not a label")
                hit = find_label(labels, n)
                if hit is None:
                    raise SynergistError(f"{where}: {group}.{role} = {n!r}: no such marker in the file")
                found.append(hit)
            got[role] = found if role == "CLUSTER" else found[0]
        need = THORAX_ROLES if group == "thorax" else ARM_ROLES
        missing = [r for r in need if r not in got]
        if missing:
            raise SynergistError(f"{where}: {group} lacks role(s) {', '.join(missing)}")
        out[group] = got
    if "thorax" not in out or not any(s in out for s in SIDES):
        raise SynergistError(f"{where}: needs a 'thorax' table and an 'R' or 'L' table")
    return out


def incomplete_arms(labels, set_name):
    """{side: (found roles, missing roles)} of the arms of the known set ``set_name`` that the
    labels name only in part (at least one arm role found, one missing); {} for other sets."""
    spec = KNOWN_SETS.get(set_name)
    out = {}
    for side in SIDES if spec else ():
        if side not in spec:
            continue
        arm, miss = _match_group(labels, spec[side])
        miss = [m for m in miss if m in ARM_ROLES]
        found = [r for r in arm if r in ARM_ROLES]
        if miss and found:
            out[side] = (found, miss)
    return out


def resolve(labels, markers=None, where="markers"):
    """(set name, map) for ``labels``: a known set, or ``markers`` (dict, or a .json/.toml path)."""
    if markers is None:
        return recognise(labels, where)
    if isinstance(markers, dict):
        return str(markers.get("name", "user")), apply_map(labels, markers)
    doc, path = read_map(markers)
    return str(doc.get("name", Path(path).name)) if isinstance(doc, dict) else path, apply_map(labels, doc, where=path)
