"""The one loader of the JSON / TOML maps and manifests the verbs read (bpy-free).

Marker maps (``--markers``), MyoArm muscle maps (``--muscle-map FILE``), study manifests and
the JSON inputs of :mod:`analysis.json_file` all come through :func:`load_doc` (or
:func:`read_text` for a CSV manifest), so a hostile or broken file is refused up front, in one
line naming the file (and the line or key where known), never with a traceback, a
RecursionError, minutes of work or gigabytes of memory:

- size: at most ``max_bytes`` (:data:`MAP_BYTES` 4 MiB for a map, :data:`MANIFEST_BYTES`
  16 MiB for a manifest), checked on the file's size before it is read;
- encoding: UTF-8 (a byte-order mark is dropped); a bad byte names its line;
- nesting: at most :data:`MAX_DEPTH` (16) levels of tables / arrays (a deeper document
  refused, never a RecursionError);
- numbers: at most :data:`MAX_NUMBER_CHARS` (40) characters each, refused before ``int()`` or
  ``float()`` sees them (Python refuses ints over 4300 digits; a 100k-digit number must not
  reach it), and finite (JSON ``NaN`` / ``Infinity``, TOML ``inf`` / ``nan`` refused);
- items: at most ``max_items`` values in the whole document (:data:`MAX_ITEMS`).

The per-key checks (:func:`number`, :func:`string`, :func:`strings`, :func:`table`) refuse a
value of the wrong type without coercing it (``height_m = "1.7"`` is refused, as is ``true``
for a number) and a number outside its physical range (:data:`RANGES`).
"""

import json
import math
import re
import tomllib
from pathlib import Path

from ..errors import SynergistError

MAP_BYTES = 4 * 2 ** 20
MANIFEST_BYTES = 16 * 2 ** 20
JSON_BYTES = 256 * 2 ** 20  # synergies / targets / arm descriptions (dense arrays)
MAX_DEPTH = 16
MAX_NUMBER_CHARS = 40
MAX_ITEMS = 2_000_000
MAX_ROWS = 100_000  # trials of a manifest
MAX_STRING_CHARS = 4096  # one name, label or path

# key -> (low, high, unit): the physical ranges of the numbers the maps and manifests hold
RANGES = {
    "height_m": (0.5, 2.5, "m"),
    "mass_kg": (20.0, 250.0, "kg"),
    "rate_hz": (1.0, 100000.0, "Hz"),
    "lowpass_hz": (0.1, 1000.0, "Hz"),
    "time_s": (0.0, 1e6, "s"),
    "fraction": (0.0, 1.0, ""),
}


class _Refused(Exception):
    """Raised inside a parser hook; turned into a SynergistError naming the file."""


def _size_text(n):
    return f"{n / 2 ** 20:.1f} MiB" if n >= 2 ** 20 else f"{n} bytes"


def read_text(path, what, max_bytes=MAP_BYTES):
    """The text of ``path`` (UTF-8, a BOM dropped): refused in one line when missing, larger
    than ``max_bytes`` or not UTF-8 (naming the line of the first bad byte)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if not p.is_file():
            raise SynergistError(f"{path}: cannot read the {what} (not a file)")
        if size > max_bytes:
            raise SynergistError(f"{path}: the {what} is {_size_text(size)}, more than the "
                                 f"{_size_text(max_bytes)} allowed")
        with open(p, "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise SynergistError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise SynergistError(f"{path}: the {what} is more than the {_size_text(max_bytes)} allowed")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise SynergistError(f"{path} line {line}: byte 0x{data[exc.start]:02x} is not UTF-8 "
                             f"(save the {what} as UTF-8)") from None


def _number_hook(kind):
    def hook(text):
        if len(text) > MAX_NUMBER_CHARS:
            raise _Refused(f"a number of {len(text)} characters (at most {MAX_NUMBER_CHARS})")
        if kind == "const":
            raise _Refused(f"{text} is not a finite number")
        return int(text) if kind == "int" else float(text)
    return hook


# a run of digits longer than any number allowed (a long decimal int or float)
_TOML_LONG_NUMBER = re.compile(r"[0-9][0-9_]{%d,}" % (MAX_NUMBER_CHARS - 1))
_TOML_STRING = re.compile(r'"""[\s\S]*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*')


_TOML_DEEP_KEY = re.compile(r"(?:[\w\-]*[ \t]*\.[ \t]*){%d}" % (MAX_DEPTH + 1))
# brackets opened one after another (``a = [[[[...`` or ``{b = {b = ...``); other deep nesting is
# caught by the RecursionError handler or the tree check after parsing
_TOML_DEEP_BRACKETS = re.compile(r"(?:[\[{][^\[\]{}\n,]{0,40}){%d}" % (MAX_DEPTH + 3))


def _line_of(text, pos):
    return text.count("\n", 0, pos) + 1


def _toml_prescan(text, path, what, max_items):
    """Refuse before tomllib sees them (its int() of 4300+ digits, its walk of dotted keys, its
    recursion on inline arrays and tables): long numbers, deeply dotted keys, too many values
    (commas and equals signs counted on the raw text). A pattern hit counts when it is still
    there once that line's strings and comment are blanked out."""
    if text.count(",") + text.count("=") > max_items:
        raise SynergistError(f"{path}: the {what} holds more than {max_items} values")
    for pattern, message in ((_TOML_LONG_NUMBER, f"a number of more than {MAX_NUMBER_CHARS} characters"),
                             (_TOML_DEEP_KEY, f"a key of more than {MAX_DEPTH} dotted parts"),
                             (_TOML_DEEP_BRACKETS, f"nesting deeper than {MAX_DEPTH} levels")):
        if pattern is _TOML_DEEP_KEY and text.count(".") <= MAX_DEPTH:
            continue
        for k, m in enumerate(pattern.finditer(text)):
            if k >= 1000:
                break
            a = text.rfind("\n", 0, m.start()) + 1
            b = text.find("\n", m.end())
            line = _TOML_STRING.sub(lambda g: " " * len(g.group(0)), text[a:b if b >= 0 else len(text)])
            if pattern.search(line):
                raise SynergistError(f"{path} line {_line_of(text, m.start())}: {message} in the {what}")


def _check_tree(doc, path, what, max_items, finite=True):
    """Walk the parsed document without recursion: depth, item count, finite numbers."""
    stack = [(doc, 1, "")]
    items = 0
    while stack:
        node, depth, key = stack.pop()
        items += 1
        if items > max_items:
            raise SynergistError(f"{path}: the {what} holds more than {max_items} values")
        if isinstance(node, (dict, list)):
            if depth > MAX_DEPTH:
                raise SynergistError(f"{path}: the {what} is nested deeper than {MAX_DEPTH} levels"
                                     f"{f' (at {key})' if key else ''}")
            children = node.items() if isinstance(node, dict) else enumerate(node)
            for k, v in children:
                stack.append((v, depth + 1, f"{key}.{k}" if key else str(k)))
        elif finite and isinstance(node, float) and not math.isfinite(node):
            raise SynergistError(f"{path}: {key or 'a value'} = {node!r} is not a finite number")
        elif isinstance(node, str) and len(node) > MAX_STRING_CHARS:
            raise SynergistError(f"{path}: {key or 'a string'} is {len(node)} characters long "
                                 f"(at most {MAX_STRING_CHARS})")


def parse(text, path, what, fmt, max_items=MAX_ITEMS, strict=True, finite=True):
    """The parsed ``text`` (``fmt`` "json" or "toml") of ``path``, checked as the module says.

    ``strict=False`` (the large JSON data files of :mod:`analysis.json_file`): long integers
    and deep nesting are still refused, but floats, NaN and the item count are left to the
    reader (a dense synergies file holds millions of numbers). ``finite=False``: TOML ``inf`` /
    ``nan`` are left to the per-key checks (which name the line)."""
    if fmt == "toml":
        _toml_prescan(text, path, what, max_items)
        try:
            doc = tomllib.loads(text, parse_float=_number_hook("float"))
        except _Refused as exc:
            raise SynergistError(f"{path}: {exc} in the {what}") from None
        except tomllib.TOMLDecodeError as exc:
            m = re.search(r"line (\d+)", str(exc))
            raise SynergistError(f"{path}{f' line {m.group(1)}' if m else ''}: not valid TOML ({what}: "
                                 f"{' '.join(str(exc).split())[:160]})") from None
        except RecursionError:
            raise SynergistError(f"{path}: the {what} is nested deeper than {MAX_DEPTH} levels") from None
        except (ValueError, MemoryError) as exc:
            raise SynergistError(f"{path}: not a valid TOML {what} ({type(exc).__name__}: "
                                 f"{' '.join(str(exc).split())[:120]})") from None
    else:
        try:
            if strict:
                doc = json.loads(text, parse_int=_number_hook("int"), parse_float=_number_hook("float"),
                                 parse_constant=_number_hook("const"))
            else:
                doc = json.loads(text, parse_int=_number_hook("int"))
        except _Refused as exc:
            raise SynergistError(f"{path}: {exc} in the {what}") from None
        except json.JSONDecodeError as exc:
            raise SynergistError(f"{path} line {exc.lineno}: not a valid JSON {what} ({exc.msg})") from None
        except RecursionError:
            raise SynergistError(f"{path}: the {what} is nested deeper than {MAX_DEPTH} levels") from None
        except (ValueError, MemoryError) as exc:
            raise SynergistError(f"{path}: not a valid JSON {what} ({type(exc).__name__}: "
                                 f"{' '.join(str(exc).split())[:120]})") from None
    if strict:
        _check_tree(doc, path, what, max_items, finite)
    return doc


def format_of(path, default="json"):
    """"json" or "toml" from the file's suffix (``default`` for others)."""
    suffix = Path(path).suffix.lower()
    return {".json": "json", ".toml": "toml"}.get(suffix, default)


def load_doc(path, what, max_bytes=MAP_BYTES, fmt=None, max_items=MAX_ITEMS, strict=True):
    """The checked document of a JSON or TOML file (``fmt``: default by suffix, else JSON)."""
    text = read_text(path, what, max_bytes)
    return parse(text, str(path), what, fmt or format_of(path), max_items=max_items, strict=strict)


# -- per-key checks ------------------------------------------------------------------------


def number(value, where, lo=None, hi=None, unit="", kind=None, integer=False):
    """``value`` as a float: a real number (not a string, not a bool), finite, within
    [lo, hi] (or the range of ``kind``, a key of :data:`RANGES`); else a one-line refusal
    naming ``where`` (file and key or line)."""
    if kind is not None:
        lo, hi, unit = RANGES[kind]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        raise SynergistError(f"{where} {_shown(value)} is not {'an integer' if integer else 'a number'}")
    v = float(value) if not isinstance(value, int) or abs(value) < 1e300 else math.inf
    if not math.isfinite(v):
        raise SynergistError(f"{where} {_shown(value)} is not a finite number")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = f"{lo:g}..{hi:g}" if lo is not None and hi is not None else (f">= {lo:g}" if lo is not None else f"<= {hi:g}")
        raise SynergistError(f"{where} {_shown(value)} is outside {rng}{' ' + unit if unit else ''}")
    return v


def number_text(text, where, lo=None, hi=None, unit="", kind=None):
    """A number written as text (a CSV cell): parsed (at most :data:`MAX_NUMBER_CHARS`
    characters), then checked as :func:`number`."""
    s = str(text).strip()
    if len(s) > MAX_NUMBER_CHARS:
        raise SynergistError(f"{where}: a number of {len(s)} characters (at most {MAX_NUMBER_CHARS})")
    try:
        v = float(s)
    except ValueError:
        raise SynergistError(f"{where} {_shown(text)} is not a number") from None
    return number(v, where, lo, hi, unit, kind)


def string(value, where, empty=False):
    """``value`` if it is a string (non-empty unless ``empty``), stripped; else a refusal."""
    if not isinstance(value, str) or (not empty and not value.strip()):
        raise SynergistError(f"{where} {_shown(value)} is not a {'' if empty else 'non-empty '}string")
    return value.strip()


def strings(value, where):
    """A list of non-empty strings (a single string is not a list)."""
    if not isinstance(value, list) or not all(isinstance(v, str) and v.strip() for v in value):
        raise SynergistError(f"{where} {_shown(value)} is not a list of non-empty strings")
    return [v.strip() for v in value]


def table(value, where):
    """``value`` if it is a table (dict); else a refusal."""
    if not isinstance(value, dict):
        raise SynergistError(f"{where} {_shown(value)} is not a table")
    return value


def _shown(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
