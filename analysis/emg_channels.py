"""Which analog channels of a recording are EMG: the one default channel choice (bpy-free).

The ``extract`` verb, :func:`~.pipeline.load_trials` and Blender's EMG list all call
:func:`default_choice`. Each channel is classified by :func:`classify` from its label, its
description and its unit, in this order:

1. a force-plate channel (FORCE_PLATFORM:CHANNEL) or a unit that EMG never has (N, N m, deg,
   rad, W, mm, g, ...) -> not EMG;
2. a label word of a force, moment, angle, power, trigger, sync, accelerometer, gyroscope or
   other non-EMG signal (``Fx1``, ``MZ2``, ``FP1``, ``Force``, ``Moment``, ``Angle``, ``Sync``,
   ``ACC X``, ...) -> not EMG;
3. a label naming a muscle (:data:`MUSCLES`: upper-limb, trunk and common lower-limb muscles in
   the spellings of the shared files and of Vicon, Delsys, Noraxon, Motion Analysis, Qualisys
   and BTS exports: ``Delt_ant``, ``DeltA``, ``Deltoid anterior``, ``Biceps``, ``Triceps``,
   ``Trap_sup``, ``Trap_inf``, ``Gd_dent``, ``Supra``, ``Infra``, ``Subscap``, ``Pec``,
   ``Gd_dors``, ``FCR``, ``ECU``, ``RT TIB.ANT.``, ``VL``, ...) or holding the word EMG
   (``Sensor 1.EMG1``) -> EMG;
4. a description word of a non-EMG signal -> not EMG; a description naming a muscle
   (``TIBIALIS ANTERIOR EMG - ELE#1``) -> EMG;
5. a description that says EMG while the label names nothing (``Voltage.1`` described as
   ``Analog EMG::Voltage``) -> *maybe*: left out, and named in a warning;
6. anything else -> not EMG.

Units V, mV, uV (or none, or digital units) are compatible with EMG. When no channel is EMG,
:func:`default_choice` raises a one-line error listing the labels and saying how to pick them.
"""

import re
from dataclasses import dataclass, field

from ..errors import SynergistError
from . import channels as _thesis


def _combos(firsts, seconds):
    return [f"{a} {b}" for a in firsts for b in seconds] + [f"{b} {a}" for a in firsts for b in seconds]


_DELT = ("delt", "deltoid", "deltoideus", "deltoids")
_TRAP = ("trap", "trapezius", "trapz")
_PEC = ("pec", "pect", "pectoralis", "pecs")
_BIC = ("biceps", "bicep", "bic")
_TRI = ("triceps", "tricep", "tri", "tric", "trp")

# canonical muscle -> spellings (words separated by spaces; each word after lower-casing and
# splitting on separators and camel case). Joined forms (``deltant``) are added automatically.
MUSCLES = {
    # shoulder and arm
    "deltoid anterior": _combos(_DELT, ("a", "ant", "anterior", "front", "clav", "clavicular")) + ["ad", "ada"],
    "deltoid middle": _combos(_DELT, ("m", "med", "mid", "middle", "medial", "lat", "lateral", "acromial"))
    + ["md", "mda"],
    "deltoid posterior": _combos(_DELT, ("p", "post", "posterior", "back", "spinal")) + ["pd", "pda"],
    "deltoid": list(_DELT),
    "biceps brachii": list(_BIC) + ["bb", "bi", "biceps brachii", "biceps br", "bic brach", "biceps brach"]
    + _combos(_BIC, ("long", "lg", "lh", "short", "sh", "sht", "caput longum", "caput breve")),
    "triceps brachii": list(_TRI) + ["tb", "triceps brachii", "triceps br", "tri brach"]
    + _combos(_TRI, ("long", "lg", "lh", "longus", "lat", "lateral", "lt", "med", "medial", "caput longum")),
    "brachialis": ["brachialis", "brach", "bra"],
    "brachioradialis": ["brachioradialis", "brachrad", "brd", "br"],
    "trapezius upper": _combos(_TRAP, ("u", "up", "upper", "sup", "superior", "desc", "descendens", "pars descendens"))
    + ["ut", "utr", "uptrap"],
    "trapezius middle": _combos(_TRAP, ("m", "mid", "middle", "med", "medius", "transversus", "transverse"))
    + ["mt", "mtr", "midtrap"],
    "trapezius lower": _combos(_TRAP, ("l", "low", "lower", "inf", "inferior", "asc", "ascendens"))
    + ["lt", "ltr", "lowtrap"],
    "trapezius": list(_TRAP),
    "serratus anterior": ["serratus", "serratus anterior", "serratus ant", "serr ant", "sa", "gd dent",
                          "grand dentele", "dentele", "dent", "serr"],
    "supraspinatus": ["supraspinatus", "supra", "supra spinatus", "sup spin", "ssp", "supsp"],
    "infraspinatus": ["infraspinatus", "infra", "infra spinatus", "inf spin", "isp", "infsp"],
    "subscapularis": ["subscapularis", "subscap", "sub scap", "ssc", "subsc"],
    "teres major": ["teres major", "teres maj", "tmaj", "teres"],
    "teres minor": ["teres minor", "teres min", "tmin"],
    "pectoralis major": list(_PEC) + ["pm", "pmaj", "pectoralis major", "pec major", "pec maj", "pect major",
                                      "pect maj", "grand pectoral", "pectoral", "pecc", "pec clav",
                                      "pec stern", "pectoralis clavicular", "pectoralis sternal",
                                      "pectoralis major clavicular", "pectoralis major sternal"],
    "pectoralis minor": ["pectoralis minor", "pec minor", "pec min", "pmin"],
    "latissimus dorsi": ["latissimus", "latissimus dorsi", "lat dorsi", "lats", "ld", "gd dors", "grand dorsal",
                         "latdors", "lasti", "lat dors"],
    "rhomboid": ["rhomboid", "rhomboids", "rhomb", "rhomboideus", "rhomboid major", "rhomboid minor"],
    "levator scapulae": ["levator scapulae", "lev scap", "levator"],
    "coracobrachialis": ["coracobrachialis", "coraco"],
    "anconeus": ["anconeus"],
    "pronator teres": ["pronator teres", "pron teres", "pronator", "pt"],
    "supinator": ["supinator"],
    "flexor carpi radialis": ["fcr", "flexor carpi radialis", "flex carpi rad", "flexor carpi rad"],
    "flexor carpi ulnaris": ["fcu", "flexor carpi ulnaris", "flex carpi uln", "flexor carpi uln"],
    "extensor carpi radialis": ["ecr", "ecrl", "ecrb", "extensor carpi radialis", "ext carpi rad",
                                "extensor carpi radialis longus", "extensor carpi radialis brevis",
                                "extensor carpi rad"],
    "extensor carpi ulnaris": ["ecu", "extensor carpi ulnaris", "ext carpi uln", "extensor carpi uln"],
    "extensor digitorum": ["edc", "extensor digitorum", "extensor digitorum communis", "ext dig"],
    "flexor digitorum": ["fds", "fdp", "flexor digitorum superficialis", "flexor digitorum profundus",
                         "flexor digitorum", "flex dig"],
    "palmaris longus": ["palmaris longus", "palmaris"],
    "wrist flexors": ["wrist flexor", "wrist flexors", "forearm flexors", "flexors", "wrstf", "wrist flex"],
    "wrist extensors": ["wrist extensor", "wrist extensors", "forearm extensors", "extensors", "wrste",
                        "wrist ext"],
    "hand muscles": ["fdi", "first dorsal interosseous", "adm", "abductor digiti minimi", "apb",
                     "abductor pollicis brevis", "fpl", "flexor pollicis longus", "opponens pollicis"],
    # neck and trunk
    "sternocleidomastoid": ["sternocleidomastoid", "scm", "sternocleido", "scm muscle"],
    "erector spinae": ["erector spinae", "erector", "es", "erector spinae lumbar", "lumbar erector",
                       "thoracic erector", "longissimus", "iliocostalis", "multifidus", "erel", "erilio",
                       "paraspinal", "paraspinals", "ilio"],
    "rectus abdominis": ["rectus abdominis", "rectus abdominus", "rectus abdominius", "rect abd", "ra",
                         "rectus abd", "abdominal", "abdominals", "abs"],
    "external oblique": ["external oblique", "ext obl", "eo", "obliquus externus", "ext oblique", "oblique",
                         "obliques", "obl ext"],
    "internal oblique": ["internal oblique", "int obl", "io", "obliquus internus", "int oblique", "obl int"],
    # hip and leg
    "gluteus maximus": ["gluteus maximus", "glut max", "glute max", "gmax", "gluteus", "glut", "glute",
                        "gluteus max"],
    "gluteus medius": ["gluteus medius", "glut med", "glute med", "gmed", "gluteus med"],
    "tensor fasciae latae": ["tfl", "tensor fasciae latae", "tensor fascia latae", "tensor fasciae"],
    "iliopsoas": ["iliopsoas", "psoas", "iliacus", "ilio psoas"],
    "adductors": ["adductor", "adductors", "adductor longus", "adductor magnus", "add long", "add mag",
                  "add", "addl", "addm"],
    "sartorius": ["sartorius", "sart"],
    "gracilis": ["gracilis", "grac"],
    "rectus femoris": ["rectus femoris", "rectus fem", "rect fem", "rf", "recfem", "quadriceps rf"],
    "vastus lateralis": ["vastus lateralis", "vastus lat", "vast lat", "vl", "vaslat", "quadriceps vl"],
    "vastus medialis": ["vastus medialis", "vastus med", "vast med", "vm", "vmo", "vasmed", "quadriceps vm"],
    "vastus intermedius": ["vastus intermedius", "vi"],
    "quadriceps": ["quadriceps", "quad", "quads"],
    "biceps femoris": ["biceps femoris", "biceps fem", "bic fem", "bf", "bfem", "bflh", "bfsh",
                       "biceps femoris long head", "lateral hamstring", "lateral hamstrings", "lat ham"],
    "semitendinosus": ["semitendinosus", "semitend", "semiten", "semit", "st", "semi tendinosus",
                       "medial hamstring", "medial hamstrings", "med ham"],
    "semimembranosus": ["semimembranosus", "semimem", "semimemb", "sm"],
    "hamstrings": ["hamstring", "hamstrings", "hams", "ham"],
    "tibialis anterior": ["tibialis anterior", "tibialis anterius", "tib ant", "tibant", "ta", "tibialis",
                          "tib anterior"],
    "gastrocnemius medialis": ["gastrocnemius medialis", "gastrocnemius medial", "gastroc med", "gas med",
                               "gastr med", "med gastroc", "medial gastrocnemius", "mg", "gm", "gasmed",
                               "gastrocnemius medial head"],
    "gastrocnemius lateralis": ["gastrocnemius lateralis", "gastrocnemius lateral", "gastroc lat", "gas lat",
                                "gastr lat", "lat gastroc", "lateral gastrocnemius", "lg", "gl", "gaslat",
                                "gastrocnemius lateral head"],
    "gastrocnemius": ["gastrocnemius", "gastroc", "gastrocs", "gas", "gast", "gastr"],
    "soleus": ["soleus", "sol"],
    "peroneus longus": ["peroneus longus", "peroneus", "peroneus l", "per long", "fibularis longus",
                        "fibularis", "pl", "perl", "peroneal", "peroneus brevis"],
    "tibialis posterior": ["tibialis posterior", "tib post"],
    "extensor digitorum longus": ["extensor digitorum longus", "edl"],
    "flexor hallucis longus": ["flexor hallucis longus", "fhl"],
    "extensor hallucis longus": ["extensor hallucis longus", "ehl"],
}

# Short forms that only count when they are the whole label (after side and sensor parts):
# inside a longer label or a description they are too ambiguous.
_SAFE_SHORT = {"pec", "fcr", "fcu", "ecr", "ecu", "edc", "fds", "fdp", "tfl", "vmo", "bic", "ecrl", "ecrb"}


def _whole_only(form):
    return " " not in form and len(form) <= 3 and form not in _SAFE_SHORT


_INDEX = {}
for _name, _forms in MUSCLES.items():
    for _form in _forms:
        _INDEX.setdefault(_form, _name)
        _INDEX.setdefault(_form.replace(" ", ""), _name)

_SIDES = {"r", "l", "right", "left", "rt", "lt", "d", "g", "dx", "sx", "li", "re"}
_EMG_WORDS = {"emg", "semg", "iemg", "emgs"}
_NOT_EMG_LABEL = re.compile(
    r"^(?:[fm][xyz]|[lr]?fp|fp[a-z]?|force|forces|moment|moments|torque|torques|mom|cop|copx|copy|cx|cy|"
    r"tz|grf|plate|platform|forceplate|angle|angles|ang|power|pwr|trigger|trig|sync|synch|synchro|"
    r"synchronisation|synchronization|switch|footswitch|footswitches|event|events|acc|accel|"
    r"accelerometer|acceleration|gyro|gyroscope|mag|magnetometer|imu|quat|quaternion|orientation|"
    r"position|pos|velocity|vel|goniometer|gonio|load|loadcell|encoder|pressure|temperature|temp|"
    r"battery|button|pulse|ttl|sound|audio|mic|microphone|ecg|ekg|eeg|resp|respiration|heart|"
    r"hr|strain|displacement|length|gps|radar|speed|timecode|clock|ref|reference|ground|gnd)$")
# Description words of non-EMG signals ("imu" is not among them: Delsys describes IMU-EMG sensors so).
_NOT_EMG_DESC = re.compile(
    r"^(?:force|forces|moment|moments|torque|cop|grf|plate|platform|forceplate|angle|angles|power|"
    r"trigger|sync|synch|synchro|switch|footswitch|accelerometer|acceleration|gyroscope|gyro|"
    r"magnetometer|goniometer|loadcell|encoder|pressure|temperature|transducer|ecg|ekg|eeg|"
    r"respiration|strain|displacement|timecode)$")
_EMG_UNITS = {"v", "mv", "uv", "µv", "μv", "volt", "volts", "millivolt", "millivolts", "microvolt",
              "microvolts", "du", "d.u.", "adc", "counts", "count", "bits", "au", "a.u.", "arb", "%mvc",
              "mvc", "nu", "-"}
_NOT_EMG_UNITS = {"n", "kn", "nm", "n.m", "n*m", "nmm", "n.mm", "n*mm", "nt", "ntmm", "ntm", "kgf",
                  "lbf", "deg", "°", "degree", "degrees", "rad", "radians", "w", "kw", "w/kg", "mm",
                  "cm", "m", "g", "m/s", "m/s2", "m/s^2", "mm/s", "deg/s", "°/s", "rad/s", "dps",
                  "n/kg", "nm/kg", "pa", "kpa", "psi", "bar", "hz", "ut", "gauss", "°c", "c", "k",
                  "bpm", "s", "ms", "kg", "lb", "j", "%bw", "bw"}


@dataclass
class ChannelKind:
    """How one channel was judged: kind "emg", "maybe" or "other", the reason in words, and the
    muscle named by its label or description (canonical name of :data:`MUSCLES`) or None."""

    label: str
    kind: str
    reason: str
    muscle: str = None


@dataclass
class Choice:
    """The default EMG channels of a recording (labels in file order) and what was left out."""

    labels: list
    left_out: list = field(default_factory=list)  # [(label, reason)]: "maybe" channels
    kinds: list = field(default_factory=list)  # ChannelKind per analog channel


def words(text):
    """Lower-case words of a label or description (camel case and separators split, trailing
    digits dropped from words that have letters: ``Delt_ant.EMG1`` -> delt, ant, emg)."""
    text = re.sub(r"([a-z])([A-Z])", r"\1 \2", str(text))
    out = []
    for w in re.split(r"[^A-Za-z0-9µμ%°]+", text.lower()):
        if not w:
            continue
        stripped = re.sub(r"\d+$", "", w)
        out.append(stripped if stripped else w)
    return out


def _unit_key(unit):
    return re.sub(r"[\s]+", "", str(unit).replace("\x00", "").strip().lower())


def muscle_in(text, whole_label=False):
    """The canonical muscle named in ``text`` (longest match of up to 4 words), or None.

    ``whole_label``: ``text`` is a channel label, so short ambiguous forms (``TA``, ``VL``, ``RF``)
    count when they are all of it (with a side prefix such as ``R_``, ``LT`` or a single ``R``/``L``
    letter glued on: ``RTA``).
    """
    stem = _thesis.stem(text)
    w = [x for x in words(stem) if not (x.isdigit() or x in _EMG_WORDS)]
    if not w:
        return None
    bare = w[1:] if len(w) > 1 and w[0] in _SIDES else w
    if len(bare) > 1 and bare[-1] in _SIDES:
        bare = bare[:-1]
    if whole_label:
        for cand in (w, bare):
            key = " ".join(cand)
            if key in _INDEX:
                return _INDEX[key]
            if "".join(cand) in _INDEX:
                return _INDEX["".join(cand)]
        if len(bare) == 1 and len(bare[0]) >= 3 and bare[0][0] in "rl" and bare[0][1:] in _INDEX:
            return _INDEX[bare[0][1:]]
    for n in range(min(4, len(w)), 0, -1):
        for i in range(len(w) - n + 1):
            gram = w[i:i + n]
            for key in (" ".join(gram), "".join(gram)):
                if key in _INDEX and not _whole_only(key):
                    return _INDEX[key]
    return _thesis.muscle_for(text) if whole_label else None


def classify(label, description="", unit="", force_plate=False):
    """A :class:`ChannelKind` for one channel (see the module docstring for the rules)."""
    label = str(label).replace("\x00", " ").strip()
    description = str(description or "").replace("\x00", " ").strip()
    u = _unit_key(unit or "")
    if force_plate:
        return ChannelKind(label, "other", "a force-plate channel")
    if u in _NOT_EMG_UNITS:
        return ChannelKind(label, "other", f"unit {unit.strip()!r} is not an EMG unit")
    lw = words(label)
    bad = [x for x in lw if _NOT_EMG_LABEL.match(x)]
    if bad:
        return ChannelKind(label, "other", f"the label says {bad[0]!r}")
    muscle = muscle_in(label, whole_label=True)
    if muscle:
        return ChannelKind(label, "emg", f"the label names {muscle}", muscle)
    if any(x in _EMG_WORDS for x in lw):
        return ChannelKind(label, "emg", "the label says EMG")
    dw = words(description)
    bad = [x for x in dw if _NOT_EMG_DESC.match(x)]
    if bad:
        return ChannelKind(label, "other", f"the description says {bad[0]!r}")
    muscle = muscle_in(description) if description else None
    if muscle:
        return ChannelKind(label, "emg", f"the description names {muscle}", muscle)
    if any(x in _EMG_WORDS for x in dw):
        return ChannelKind(label, "maybe", "the description says EMG but the label names no muscle")
    return ChannelKind(label, "other", "nothing in its label, description or unit says EMG")


def classify_recording(rec):
    """A :class:`ChannelKind` for each analog channel of a recording."""
    labels = list(rec.analog_labels)
    units = list(getattr(rec, "analog_units", None) or [])
    desc = list(getattr(rec, "analog_descriptions", None) or [])
    plates = set(getattr(rec, "force_plate_labels", None) or [])
    out = []
    for i, lab in enumerate(labels):
        out.append(classify(lab, desc[i] if i < len(desc) else "", units[i] if i < len(units) else "",
                            force_plate=lab in plates))
    return out


def listing(labels, limit=300):
    """Labels joined with commas, cut after about ``limit`` characters with a count of the rest."""
    text = ", ".join(labels)
    if len(text) <= limit:
        return text
    cut = text[:limit].rsplit(", ", 1)[0]
    return f"{cut}, ... ({len(labels) - cut.count(', ') - 1} more)"


def default_choice(rec):
    """The channels of ``rec`` that look like EMG (a :class:`Choice`); a one-line error when none do."""
    kinds = classify_recording(rec)
    picked = [k.label for k in kinds if k.kind == "emg"]
    left = [(k.label, k.reason) for k in kinds if k.kind == "maybe"]
    if not picked:
        raise SynergistError(
            f"{rec.path}: no channel looks like EMG (channels: {listing(list(rec.analog_labels)) or 'none'}); "
            "pick them with --channels LABEL,LABEL or a regular expression (in Blender: tick them in "
            "the EMG channel list)")
    return Choice(labels=picked, left_out=left, kinds=kinds)


def left_out_message(rec, left_out):
    """The warning naming EMG-looking channels the default choice left out, or None."""
    if not left_out:
        return None
    names = [lab for lab, _ in left_out]
    return (f"{rec.path}: {len(names)} channel(s) might be EMG but were left out ({listing(names)}): "
            f"{left_out[0][1]}; pick them with --channels to include them")
