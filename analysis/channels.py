"""Map recording channel labels to the thesis's muscle names (bpy-free).

Labels in the wild look like ``Delt_ant.EMG1``, ``DeltA``, ``deltoid anterior``,
``R Biceps``, ``Triceps.EMG5`` or ``Pec.IM EMG12``. :func:`muscle_for` strips the sensor
suffix (``.EMG1``, ``EMG 3``, ``IM EMG12``), a side prefix (``R``, ``L``, ``right``), splits the
rest into lower-case words and matches them against :data:`ALIASES`. A label that matches no
muscle maps to its cleaned stem (``Supra.EMG9`` -> ``Supra``), so distinct channels stay distinct.

Muscle names are those of the thesis (Table 3.1): EreL, ErIlio, Lasti, TrapU, TrapM, TrapL,
DeltP, DeltA, DeltM, PecC, PecS, Bic, TrpLg, TrpLt, WrstE, WrstF. ``Triceps`` alone is the long
head (TrpLg), the head the character's elbow extensor m4 stands for.
"""

import re

MUSCLES = ["EreL", "ErIlio", "Lasti", "TrapU", "TrapM", "TrapL", "DeltP", "DeltA", "DeltM",
           "PecC", "PecS", "Bic", "TrpLg", "TrpLt", "WrstE", "WrstF"]

# Each muscle: alternative word sequences (after cleaning); a label matches when its words
# equal one of them. Abbreviated words are listed with their long forms.
_DELT = ("delt", "deltoid", "deltoideus")
_ANT = ("a", "ant", "anterior", "front")
_MED = ("m", "med", "mid", "middle", "medial", "lat", "lateral")
_POST = ("p", "post", "posterior", "back")
_TRAP = ("trap", "trapezius", "trapz")
_UP = ("u", "sup", "superior", "upper", "desc", "descendens")
_MID = ("m", "med", "mid", "middle", "medius", "transversus", "transverse")
_LOW = ("l", "inf", "inferior", "lower", "low", "asc", "ascendens")


def _pairs(first, second):
    return [(a, b) for a in first for b in second] + [(b, a) for a in first for b in second]


ALIASES = {
    "DeltA": _pairs(_DELT, _ANT) + [("ad",), ("deltant",), ("ada",)],
    "DeltM": _pairs(_DELT, _MED) + [("md",), ("deltmed",)],
    "DeltP": _pairs(_DELT, _POST) + [("pd",), ("deltpost",)],
    "TrapU": _pairs(_TRAP, _UP) + [("ut",), ("uptrap",)],
    "TrapM": _pairs(_TRAP, _MID) + [("mt",)],
    "TrapL": _pairs(_TRAP, _LOW) + [("lt",), ("lowtrap",)],
    "Bic": [("bic",), ("bi",), ("biceps",), ("bb",), ("biceps", "brachii")]
           + _pairs(("biceps", "bic"), ("long", "lg", "lh", "short", "sh", "brachii")),
    "TrpLg": [("trp", "lg"), ("tri",), ("triceps",), ("tb",), ("triceps", "brachii"), ("trplg",)]
             + _pairs(("triceps", "tri", "trp"), ("long", "lg", "lh", "longus")),
    "TrpLt": [("trp", "lt"), ("trplt",)] + _pairs(("triceps", "tri", "trp"), ("lateral", "lat", "lth")),
    "WrstF": [("wrstf",), ("fcr",), ("fcu",), ("flexors",), ("wrist", "flexor"), ("wrist", "flexors"),
              ("forearm", "flexors"), ("flexor", "carpi", "radialis"), ("flexor", "carpi", "ulnaris"),
              ("wrst", "f")],
    "WrstE": [("wrste",), ("ecr",), ("ecu",), ("extensors",), ("wrist", "extensor"),
              ("wrist", "extensors"), ("forearm", "extensors"), ("extensor", "carpi", "radialis"),
              ("extensor", "carpi", "ulnaris"), ("wrst", "e")],
    "PecC": [("pecc",), ("pec", "clav"), ("pec", "c"), ("pectoralis", "clavicular"),
             ("pectoralis", "major", "clavicular")],
    "PecS": [("pecs",), ("pec", "stern"), ("pec", "s"), ("pectoralis", "sternal"),
             ("pectoralis", "major", "sternal")],
    "Lasti": [("lasti",), ("lat", "dorsi"), ("latissimus",), ("latissimus", "dorsi"), ("ld",),
              ("gd", "dors"), ("grand", "dorsal")],
    "EreL": [("erel",), ("erector", "spinae"), ("erector", "spinae", "lumbar"), ("es",)],
    "ErIlio": [("erilio",), ("iliocostalis",), ("erector", "iliocostalis"), ("ilio",)],
}

_INDEX = {}
for _muscle, _forms in ALIASES.items():
    for _form in _forms:
        _INDEX.setdefault(tuple(_form), _muscle)
for _muscle in MUSCLES:
    _INDEX[(_muscle.lower(),)] = _muscle

_SUFFIX = re.compile(r"[\s._:\-]*(?:im\s*)?(?:emg|semg)\s*\d*\s*$", re.IGNORECASE)
_SIDE = {"r", "l", "right", "left", "rt", "lt_side", "d", "g"}


def stem(label):
    """The label without spaces at the ends and without a sensor suffix (``.EMG1``, ``IM EMG12``)."""
    s = str(label).strip()
    out = _SUFFIX.sub("", s).strip(" ._:-")
    return out or s


def _words(text):
    # Split camel case (DeltA -> Delt A) and on separators.
    text = re.sub(r"([a-z])([A-Z])", r"\1 \2", text)
    return [w for w in re.split(r"[^A-Za-z0-9]+", text.lower()) if w]


def muscle_for(label):
    """The thesis muscle name for a channel label, or None when nothing matches."""
    s = stem(label)
    if s in MUSCLES:
        return s
    candidates = [_words(s), [w for w in re.split(r"[^a-z0-9]+", s.lower()) if w]]
    for words in candidates:
        for trial in (words, words[1:] if words and words[0] in _SIDE else None):
            if trial:
                hit = _INDEX.get(tuple(trial))
                if hit:
                    return hit
                hit = _INDEX.get(("".join(trial),))
                if hit:
                    return hit
    return None


def name_for(label):
    """The muscle name for a label: :func:`muscle_for`, else the label's cleaned stem."""
    return muscle_for(label) or stem(label)


def match(labels, muscles):
    """Map each wanted muscle name to the one label in ``labels`` naming it.

    Returns dict muscle -> label; muscles with no label are missing from it. A muscle named by
    several labels raises ValueError (the caller words it for its file).
    """
    found = {}
    wanted = set(muscles)
    for label in labels:
        name = muscle_for(label)
        if name is None and stem(label) in wanted:
            name = stem(label)
        if name is None and str(label).strip() in wanted:
            name = str(label).strip()
        if name in wanted:
            if name in found:
                raise ValueError(f"muscle {name} is named by two channels, {found[name]!r} and {label!r}")
            found[name] = label
    return found
