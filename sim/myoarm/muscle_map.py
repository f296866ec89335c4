"""EMG channels -> MyoArm muscles, and what drives the muscles no channel reaches (bpy-free).

:data:`DICTIONARY` maps the common surface and fine-wire recording sites to MoBL-ARMS muscle
names. Channel names are matched after cleaning (``analysis.channels.stem``: ``Delt_ant.EMG1``
-> ``delt_ant``; case, spaces, ``_``/``-``/``.`` ignored), first against the dictionary's own
spellings (the shared files' ``Delt_ant``, ``Biceps``, ``Supra``, ``Gd_dors``, ... and full
names), then through ``analysis.channels.muscle_for`` for the thesis's names (``DeltA``,
``Bic``, ``TrpLg``, ``WrstF``, ...). ``Triceps`` drives all three heads, and so does the
thesis's ``TrpLg`` (the channel naming folds a plain ``Triceps`` label into it); when two
channels claim one muscle, the more specific one (fewer muscles) wins, so a recorded
``TrpLt`` (lateral head) takes TRIlat from ``TrpLg``. A row named exactly like a model muscle
(``DELT1``, ``BIClong``: the synergies ``motion-synergies --model myoarm`` writes) drives that
muscle alone.

Channels of muscles that act on the scapula or trunk only (trapezius, serratus anterior,
rhomboids, levator scapulae, erector spinae) are *not mapped*: MyoArm has no muscle there
(its shoulder girdle is kinematic). They still shape the synergies; the report names them.

Unmapped MyoArm muscles (no channel) get one of two documented treatments:

- ``"baseline"``: a constant excitation ``baseline`` (default 0.02, a small tonic level);
- ``"neighbour"``: the excitation row of a named neighbour (:data:`NEIGHBOURS`: a muscle of
  the same compartment and action, e.g. TMIN <- INFSP, BRA <- BIClong), if that neighbour is
  driven by a channel; otherwise the baseline.

File form (JSON or TOML, for the CLI), every key optional::

    {"channels": {"Delt_ant": ["DELT1"], "MyChannel": ["BRD"]},   # add to / override the dictionary
     "unmapped": "neighbour",                                    # or "baseline"
     "baseline": 0.02,
     "neighbours": {"TMIN": "INFSP"},                            # override the neighbour table
     "muscles": {"BRA": {"treatment": "baseline", "value": 0.05}}}  # per-muscle treatment
"""

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...analysis import channels as Ch
from ...errors import SynergistError

# cleaned spelling -> MyoArm muscles
DICTIONARY = {
    # deltoid
    "delt_ant": ("DELT1",), "deltoid_anterior": ("DELT1",), "deltant": ("DELT1",), "delta": ("DELT1",),
    "delt_med": ("DELT2",), "deltoid_middle": ("DELT2",), "deltoid_medial": ("DELT2",), "deltm": ("DELT2",),
    "delt_post": ("DELT3",), "deltoid_posterior": ("DELT3",), "deltp": ("DELT3",),
    # rotator cuff
    "supra": ("SUPSP",), "supraspinatus": ("SUPSP",), "supsp": ("SUPSP",),
    "infra": ("INFSP",), "infraspinatus": ("INFSP",), "infsp": ("INFSP",),
    "subscap": ("SUBSC",), "subscapularis": ("SUBSC",), "subsc": ("SUBSC",),
    "teres_minor": ("TMIN",), "tmin": ("TMIN",), "teres_major": ("TMAJ",), "tmaj": ("TMAJ",),
    # pectoralis major, latissimus dorsi, coracobrachialis
    "pec": ("PECM1", "PECM2", "PECM3"), "pectoralis": ("PECM1", "PECM2", "PECM3"),
    "pectoralis_major": ("PECM1", "PECM2", "PECM3"), "pecm": ("PECM1", "PECM2", "PECM3"),
    "pecc": ("PECM1",), "pec_clav": ("PECM1",), "pecs": ("PECM2", "PECM3"), "pec_stern": ("PECM2", "PECM3"),
    "gd_dors": ("LAT1", "LAT2", "LAT3"), "lasti": ("LAT1", "LAT2", "LAT3"), "lat_dorsi": ("LAT1", "LAT2", "LAT3"),
    "latissimus": ("LAT1", "LAT2", "LAT3"), "latissimus_dorsi": ("LAT1", "LAT2", "LAT3"),
    "coracobrachialis": ("CORB",), "corb": ("CORB",),
    # elbow
    "biceps": ("BIClong", "BICshort"), "bic": ("BIClong", "BICshort"), "biceps_brachii": ("BIClong", "BICshort"),
    "biceps_long": ("BIClong",), "biceps_short": ("BICshort",),
    "triceps": ("TRIlong", "TRIlat", "TRImed"), "tri": ("TRIlong", "TRIlat", "TRImed"),
    "triceps_brachii": ("TRIlong", "TRIlat", "TRImed"),
    "trplg": ("TRIlong", "TRIlat", "TRImed"), "triceps_long": ("TRIlong",), "trplt": ("TRIlat",), "triceps_lateral": ("TRIlat",),
    "triceps_medial": ("TRImed",), "brachialis": ("BRA",), "bra": ("BRA",),
    "brachioradialis": ("BRD",), "brd": ("BRD",), "anconeus": ("ANC",), "anc": ("ANC",),
    # forearm and wrist
    "supinator": ("SUP",), "pronator_teres": ("PT",), "pt": ("PT",), "pronator_quadratus": ("PQ",), "pq": ("PQ",),
    "fcr": ("FCR",), "flexor_carpi_radialis": ("FCR",), "fcu": ("FCU",), "flexor_carpi_ulnaris": ("FCU",),
    "pl": ("PL",), "palmaris_longus": ("PL",),
    "ecrl": ("ECRL",), "extensor_carpi_radialis_longus": ("ECRL",), "ecrb": ("ECRB",),
    "extensor_carpi_radialis_brevis": ("ECRB",), "ecr": ("ECRL", "ECRB"), "extensor_carpi_radialis": ("ECRL", "ECRB"),
    "ecu": ("ECU",), "extensor_carpi_ulnaris": ("ECU",),
    "wrstf": ("FCR", "FCU", "PL"), "wrist_flexors": ("FCR", "FCU", "PL"), "forearm_flexors": ("FCR", "FCU", "PL"),
    "wrste": ("ECRL", "ECRB", "ECU"), "wrist_extensors": ("ECRL", "ECRB", "ECU"),
    "forearm_extensors": ("ECRL", "ECRB", "ECU"),
    "fds": ("FDS2", "FDS3", "FDS4", "FDS5"), "fdp": ("FDP2", "FDP3", "FDP4", "FDP5"),
    "edc": ("EDC2", "EDC3", "EDC4", "EDC5"),
}

# channels whose muscles act on the scapula or trunk only: reported, not mapped
NOT_MAPPED = {
    "trap_sup": "trapezius (scapula)", "trap_inf": "trapezius (scapula)", "trap_med": "trapezius (scapula)",
    "trapu": "trapezius (scapula)", "trapm": "trapezius (scapula)", "trapl": "trapezius (scapula)",
    "trapezius": "trapezius (scapula)", "gd_dent": "serratus anterior (scapula)",
    "serratus": "serratus anterior (scapula)", "serratus_anterior": "serratus anterior (scapula)",
    "rhomboid": "rhomboids (scapula)", "rhomboids": "rhomboids (scapula)",
    "levator_scapulae": "levator scapulae (scapula)", "erel": "erector spinae (trunk)",
    "erilio": "iliocostalis (trunk)", "erector_spinae": "erector spinae (trunk)",
}

# unmapped muscle -> neighbour whose excitation it takes (same compartment and action)
NEIGHBOURS = {
    "DELT2": "DELT1", "SUPSP": "DELT2", "INFSP": "DELT3", "TMIN": "INFSP", "SUBSC": "PECM3",
    "TMAJ": "LAT2", "CORB": "PECM1", "PECM1": "DELT1", "PECM2": "PECM1", "PECM3": "PECM2",
    "LAT1": "LAT2", "LAT2": "TRIlong", "LAT3": "LAT2",
    "TRIlat": "TRIlong", "TRImed": "TRIlong", "ANC": "TRImed", "BICshort": "BIClong", "BRA": "BIClong",
    "BRD": "BIClong", "SUP": "BIClong", "PT": "FCR", "PQ": "PT",
    "FCR": "PL", "FCU": "FCR", "PL": "FCR", "ECRL": "ECRB", "ECRB": "ECRL", "ECU": "ECRB",
    "FDS2": "FCR", "FDS3": "FCR", "FDS4": "FCU", "FDS5": "FCU", "FDP2": "FCR", "FDP3": "FCR",
    "FDP4": "FCU", "FDP5": "FCU", "FPL": "FCR", "EDC2": "ECRB", "EDC3": "ECRB", "EDC4": "ECU",
    "EDC5": "ECU", "EDM": "ECU", "EIP": "ECRB", "EPL": "ECRL", "EPB": "ECRL", "APL": "ECRL",
}
BASELINE = 0.02
TREATMENTS = ("baseline", "neighbour")


def clean(name):
    """Canonical spelling of a channel name: sensor suffix off, lower case, words joined by _."""
    s = Ch.stem(name)
    s = re.sub(r"([a-z])([A-Z])(?=[a-z]|$)", r"\1_\2", s) if not s.isupper() and "_" not in s else s
    return "_".join(w for w in re.split(r"[^A-Za-z0-9]+", s.lower()) if w)


def _lookup(name, table):
    key = clean(name)
    for k in (key, key.replace("_", "")):
        if k in table:
            return table[k]
    thesis = Ch.muscle_for(name)
    if thesis is not None:
        for k in (thesis.lower(), clean(thesis)):
            if k in table:
                return table[k]
    return None


@dataclass
class MuscleMap:
    """The map of one recording onto a model's muscles (see the module doc)."""

    channels: list                    # recorded channel (synergy muscle) names, W's row order
    muscles: tuple                    # the model's muscles, in the simulation's order
    source: dict                      # muscle -> ("channel", ch) | ("neighbour", m, ch) | ("baseline", value)
    not_mapped: dict                  # channel -> reason
    unused: list = field(default_factory=list)  # channels mapped to muscles the model lacks

    def weights(self, W):
        """(muscles x N) synergy weights from W (channels x N, or T x channels x N)."""
        W = np.asarray(W, dtype=float)
        if W.shape[-2] != len(self.channels):
            raise SynergistError(f"muscle map: W has {W.shape[-2]} rows, the map {len(self.channels)} channels")
        out = np.zeros(W.shape[:-2] + (len(self.muscles), W.shape[-1]))
        for i, m in enumerate(self.muscles):
            src = self.source[m]
            if src[0] != "baseline":
                out[..., i, :] = W[..., self.channels.index(src[-1]), :]
        return out

    def baseline(self):
        """(muscles,) constant excitations of the baseline-treated muscles (0 elsewhere)."""
        return np.array([s[1] if s[0] == "baseline" else 0.0 for s in (self.source[m] for m in self.muscles)])

    def excitations(self, W, C):
        """Excitations (T x muscles) in [0, 1]: a = W_model c + baseline, clipped."""
        C = np.asarray(C, dtype=float)
        Wm = self.weights(W)
        a = (Wm @ C).T if Wm.ndim == 2 else np.einsum("tmn,nt->tm", Wm, C)
        if not np.all(np.isfinite(a)):
            raise SynergistError("muscle map: W or C holds NaN or infinite values")
        return np.clip(a + self.baseline()[None], 0.0, 1.0)

    def report(self):
        """JSON-ready: which muscle is driven by what, and the channels left out."""
        rows = []
        for m in self.muscles:
            s = self.source[m]
            text = {"channel": lambda: f"channel {s[1]}", "neighbour": lambda: f"neighbour {s[1]} (channel {s[2]})",
                    "baseline": lambda: f"baseline {s[1]:g}"}[s[0]]()
            rows.append({"muscle": m, "treatment": s[0], "driven_by": text})
        return {"muscles": rows, "not_mapped": [{"channel": c, "reason": r} for c, r in self.not_mapped.items()],
                "unused_channels": list(self.unused),
                "driven": sum(r["treatment"] != "baseline" for r in rows), "total": len(rows)}


def load_settings(path):
    """Map settings from a JSON or TOML file (see the module doc), checked by
    :func:`check_settings`; read through ``analysis.bounded_input`` (4 MiB, UTF-8, 16 levels,
    short finite numbers), every refusal one line naming the file and key."""
    from ...analysis import bounded_input

    data = bounded_input.load_doc(path, "muscle map", max_bytes=bounded_input.MAP_BYTES)
    return check_settings(data, str(path))


SETTING_KEYS = ("channels", "unmapped", "baseline", "neighbours", "muscles")
MUSCLE_KEYS = ("treatment", "value", "neighbour")


def check_settings(data, where="muscle map"):
    """``data`` (the file form) with every key's type and range checked, never coerced: a
    one-line SynergistError naming ``where`` and the key otherwise."""
    from ...analysis import bounded_input as B

    if not isinstance(data, dict):
        raise SynergistError(f"{where}: the muscle map must be a table/object")
    _keys_and_levels(data, SETTING_KEYS, where, "", "unknown muscle-map key", "unmapped", "baseline")
    for ch, v in B.table(data.get("channels", {}), f"{where}: channels").items():
        names = [v] if isinstance(v, str) else v
        if not isinstance(names, list) or not names or not all(isinstance(m, str) and m for m in names):
            raise SynergistError(f"{where}: channels.{ch} = {v!r} must be a muscle name or a list of muscle names")
    for m, n in B.table(data.get("neighbours", {}), f"{where}: neighbours").items():
        B.string(n, f"{where}: neighbours.{m}")
    for m, spec in B.table(data.get("muscles", {}), f"{where}: muscles").items():
        B.table(spec, f"{where}: muscles.{m}")
        _keys_and_levels(spec, MUSCLE_KEYS, where, f"muscles.{m}.", f"muscles.{m}: unknown key", "treatment", "value")
        if "neighbour" in spec:
            B.string(spec["neighbour"], f"{where}: muscles.{m}.neighbour")
    return data


def _keys_and_levels(table, allowed, where, prefix, unknown, treatment, level):
    """A map table's keys among ``allowed``; its ``treatment`` key 'baseline' or 'neighbour'; its
    ``level`` key a fraction in [0, 1]; messages name ``where`` and the key (after ``prefix``)."""
    from ...analysis import bounded_input as B

    extra = sorted((k for k in table if k not in allowed), key=str)
    if extra:
        raise SynergistError(f"{where}: {unknown} {extra[0]!r} (use {', '.join(allowed)})")
    if treatment in table and (not isinstance(table[treatment], str) or table[treatment] not in TREATMENTS):
        raise SynergistError(f"{where}: {prefix}{treatment} = {table[treatment]!r} must be 'baseline' or 'neighbour'")
    if level in table:
        B.number(table[level], f"{where}: {prefix}{level}", kind="fraction")


def build(channels, muscles, settings=None):
    """:class:`MuscleMap` of recorded ``channels`` (names, W's rows) onto the model's
    ``muscles``. ``settings``: a dict as in the file form (or a path to such a file)."""
    where = "muscle map"
    if isinstance(settings, (str, Path)):
        where = f"{settings}: muscle map"
        settings = load_settings(settings)
    settings = dict(check_settings(settings or {}))
    muscles = tuple(muscles)
    treatment = settings.get("unmapped", "neighbour")
    if treatment not in TREATMENTS:
        raise SynergistError(f"{where}: unmapped = {treatment!r} must be 'baseline' or 'neighbour'")
    base = settings.get("baseline", BASELINE)
    if not isinstance(base, (int, float)) or not 0 <= base <= 1:
        raise SynergistError(f"{where}: baseline = {base!r} must be a number in [0, 1]")
    extra = {clean(k): tuple([v] if isinstance(v, str) else v) for k, v in (settings.get("channels") or {}).items()}
    for k, v in extra.items():
        bad = [m for m in v if m not in muscles]
        if bad:
            raise SynergistError(f"{where}: channel {k!r} names {bad[0]!r}, not a muscle of the model")
    table = {**DICTIONARY, **extra}
    neighbours = {**NEIGHBOURS, **(settings.get("neighbours") or {})}
    per_muscle = settings.get("muscles") or {}
    for m, spec in per_muscle.items():
        if m not in muscles:
            raise SynergistError(f"{where}: muscles.{m} is not a muscle of the model")
        if not isinstance(spec, dict) or spec.get("treatment", treatment) not in TREATMENTS:
            raise SynergistError(f"{where}: muscles.{m} needs a treatment 'baseline' or 'neighbour'")
    channels = [str(c) for c in channels]
    if len(set(channels)) != len(channels):
        raise SynergistError("muscle map: two synergy rows share one channel name")
    source, not_mapped, unused, claims = {}, {}, [], {}
    for ch in channels:
        # the map's own table first; a row already named after a model muscle (MyoArm's own synergies,
        # e.g. ``motion-synergies --model myoarm``) drives that muscle; else the dictionary
        hit = table.get(clean(ch)) if clean(ch) in extra else (ch,) if ch in muscles else _lookup(ch, table)
        if hit is None:
            reason = _lookup(ch, NOT_MAPPED)
            not_mapped[ch] = (f"acts on the {reason.split('(')[1][:-1]} only: {reason.split(' (')[0]} has no "
                              "MyoArm muscle") if reason else "no MyoArm muscle in the dictionary for this channel"
            continue
        present = [m for m in hit if m in muscles]
        if not present:
            unused.append(ch)
        for m in present:
            if m in source:
                if claims[m] == len(present):
                    raise SynergistError(f"{where}: muscle {m} is driven by two channels, {source[m][1]!r} and {ch!r}")
                if claims[m] < len(present):
                    continue  # the earlier, more specific channel keeps it
            source[m] = ("channel", ch)
            claims[m] = len(present)
    driven = dict(source)
    for m in muscles:
        if m in source:
            continue
        own = per_muscle.get(m, {})
        how = own.get("treatment", treatment)
        value = own.get("value", base)
        if not isinstance(value, (int, float)) or not 0 <= value <= 1:
            raise SynergistError(f"{where}: muscles.{m}.value = {value!r} must be in [0, 1]")
        if how == "neighbour":
            n = own.get("neighbour", neighbours.get(m))
            seen = set()
            while n is not None and n not in driven and n not in seen:  # follow the chain to a driven muscle
                seen.add(n)
                n = neighbours.get(n)
            if n in driven:
                source[m] = ("neighbour", n, driven[n][1])
                continue
        source[m] = ("baseline", float(value))
    return MuscleMap(channels, muscles, source, not_mapped, unused)
