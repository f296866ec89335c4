"""A seeded fuzz of every input file a user hands the verbs: no internal error, no hang, no blow-up.

Mutants (byte flips, overwritten words and floats, truncations, duplicated / cut blocks, huge
numbers, deep nesting, wrong types, non-UTF-8 bytes, byte-order marks, oversized files) of

- the shared C3D files: the small sample files through ``angles`` and ``extract``, the shared
  pitch through ``angles``;
- marker maps (JSON / TOML) through ``angles PITCH --markers MAP`` (angles.png a placeholder:
  the figure is 90 % of a run and not what is fuzzed here);
- MyoArm muscle maps (JSON / TOML) through ``simulate --model myoarm --muscle-map MAP`` (the map
  is read first; the targets are an empty file) and ``sim.myoarm.muscle_map.build``;
- study manifests (CSV / TOML) through ``study MANIFEST`` (trial files empty: the manifest is
  read, the loading of the first trial fails);

each run in-process by ``synergist.cli.main`` in one child process (so its peak memory is its
own: VmHWM). Asserted: the exit code is 0 or 1 (never 3, an internal error), a failure is one
``error:`` line naming a file of the case (at most 6000 characters: a 100k-digit number is not
echoed back), every case takes < 10 s, the child's peak RSS is
< 500 MB, and the whole fuzz finishes within its budget. :data:`SEED` fixes every mutant; a
failing case is printed with its seed, kind and file so it can be rebuilt alone
(``python tests/core/test_fuzz_inputs.py --child OUT DIR --only NAME``).
"""

import contextlib
import io
import json
import os
import random
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

SEED = int(os.environ.get("SYNERGIST_FUZZ_SEED", 20261220))  # the recorded seed; override to explore
DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
SMALL = [DATA / "c3d-samples" / "sample01" / "Eb015pi.c3d", DATA / "c3d-samples" / "sample08" / "TESTAPI.c3d"]
PITCH = DATA / "real-throws" / "001002_003132_72_216_001_FF_924.c3d"
COUNTS = {"c3d_small": 300, "c3d_pitch": 6, "marker_map": 80, "muscle_map": 90, "manifest": 140}
CASE_LIMIT_S = 10.0
BUDGET_S = 100.0  # the child's whole run (about 35 s on 2 busy cores); CI's limit is 2 minutes
PEAK_MB = 500.0
MESSAGE_CHARS = 6000  # a refusal quotes at most a name or path (4096 characters), never a 100k-digit value

# -- valid inputs the mutants start from -----------------------------------------------------------

MARKER_MAP = {"name": "pig", "thorax": {"C7": "C7", "IJ": "CLAV", "PX": "STRN", "T8": "T10"},
              "R": {"SHO": "RSHO", "EL": "RELB", "EM": "RMELB", "RS": "RWRA", "US": "RWRB", "HAND": "RFIN",
                    "CLUSTER": ["RUPA"]},
              "L": {"SHO": "LSHO", "EL": "LELB", "EM": "LMELB", "RS": "LWRA", "US": "LWRB", "HAND": "LFIN"}}
MUSCLE_MAP = {"channels": {"Delt_ant": ["DELT1"], "MyChannel": "BRD"}, "unmapped": "neighbour", "baseline": 0.02,
              "neighbours": {"TMIN": "INFSP"}, "muscles": {"BRA": {"treatment": "baseline", "value": 0.05}}}
MANIFEST_TOML = """[study]
name = "fuzz"
conditions = ["2m", "7m"]
muscles = ["DeltA", "Bic"]
hand_marker = "RHAND"
channels = { DeltA = "Delt_ant", Bic = "Biceps" }
subsets = { S = ["DeltA"] }
lowpass_hz = 6.0

[[subject]]
name = "S01"
height_m = 1.78
mass_kg = 72.0
"""
TRIAL_FILES = ("a.c3d", "b.c3d", "c.c3d", "d.c3d")
MANIFEST_TOML += "".join(f'\n[[trial]]\nfile = "{f}"\nsubject = "S01"\ncondition = "{c}"\n'
                         for f, c in zip(TRIAL_FILES, ("2m", "2m", "7m", "7m")))
MANIFEST_CSV = ("file,subject,condition,height_m,mass_kg,hand_marker,channels,name\n"
                "a.c3d,S01,2m,1.78,72,RHAND,DeltA=Delt_ant;Bic=Biceps,t1\n"
                "b.c3d,S01,2m,1.78,72,RHAND,DeltA=Delt_ant;Bic=Biceps,t2\n"
                "c.c3d,S01,7m,1.78,72,RHAND,DeltA=Delt_ant;Bic=Biceps,t3\n"
                "d.c3d,S01,7m,1.78,72,RHAND,DeltA=Delt_ant;Bic=Biceps,t4\n")


def _toml(doc, prefix=""):
    """A small TOML writer for the maps (tables of strings, numbers, lists of strings)."""
    plain = [(k, v) for k, v in doc.items() if not isinstance(v, dict)]
    out = [f"{k} = {json.dumps(v)}" for k, v in plain]
    for k, v in doc.items():
        if isinstance(v, dict):
            name = f"{prefix}{k}"
            if not all(isinstance(x, dict) for x in v.values()) or not v:
                out.append(f"\n[{name}]")
            out.append(_toml(v, prefix=f"{name}."))
    return "\n".join(out) + "\n"


# -- mutations ----------------------------------------------------------------------------------

HUGE = ["9" * 100_000, "1" + "0" * 400, "1e308", "-1e308", "1e-300", "1e400", "-0", "0", "-1", "4294967296",
        "nan", "inf", "-inf", "NaN", "Infinity", "0x7fffffff", "1_000"]
WRONG = ['"1.7"', '"72"', "[1, 2]", "{}", "true", "false", "null", '""', '"' + "x" * 100_000 + '"', '[[["a"]]]',
         '["RSHO", 3]', "{a = 1}", '{"a": 1}', "3", '"RSHO"', '"baseline"', '"none"']
VALUE = __import__("re").compile(r'(?<=[=:])[ \t]*("(?:[^"\\\n]|\\.)*"|\[[^\[\]\n]*\]|\{[^{}\n]*\}|[-+\w.]+)')


def _deep(rng, fmt):
    n = rng.choice([17, 64, 1000, 100_000])
    if fmt == "toml" and rng.random() < 0.5:
        return "{a = " * n + "1" + "}" * n
    return "[" * n + "1" + "]" * n


def mutate_text(rng, text, fmt):
    """(kind, bytes) of one mutant of a text input (``fmt`` json | toml | csv)."""
    kind = rng.choice(["flip", "truncate", "dup_lines", "dup_many", "huge", "wrong", "deep", "non_utf8",
                       "bom", "utf16", "empty", "delete_line", "oversize", "nul", "swap_lines", "value_swap"])
    data = text.encode()
    lines = text.splitlines(keepends=True)
    if kind == "flip":
        b = bytearray(data)
        for _ in range(rng.randint(1, 8)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        return kind, bytes(b)
    if kind == "truncate":
        return kind, data[:rng.randrange(len(data))]
    if kind == "dup_lines":
        i = rng.randrange(len(lines))
        j = min(len(lines), i + rng.randint(1, 6))
        return kind, "".join(lines[:j] + lines[i:j] * rng.randint(1, 3) + lines[j:]).encode()
    if kind == "dup_many":  # many rows (a manifest), or a long duplicated block
        i = rng.randrange(1, len(lines))
        j = min(len(lines), i + rng.randint(1, 5))
        return kind, "".join(lines[:j] + lines[i:j] * rng.choice([1000, 30_000]) + lines[j:]).encode()
    if kind in ("huge", "wrong", "deep", "value_swap"):
        if fmt == "csv":
            rows = [ln.rstrip("\n").split(",") for ln in lines]
            r = rng.randrange(len(rows))
            c = rng.randrange(len(rows[r]))
            rows[r][c] = (rng.choice(HUGE) if kind == "huge" else
                          rng.choice(WRONG).strip('"') if kind == "wrong" else _deep(rng, fmt) if kind == "deep"
                          else rng.choice([x for row in rows for x in row]))
            return kind, "\n".join(",".join(row) for row in rows).encode() + b"\n"
        spans = list(VALUE.finditer(text))
        m = rng.choice(spans)
        new = (rng.choice(HUGE) if kind == "huge" else rng.choice(WRONG) if kind == "wrong"
               else _deep(rng, fmt) if kind == "deep" else rng.choice(spans).group(1))
        return kind, (text[:m.start(1)] + new + text[m.end(1):]).encode()
    if kind == "non_utf8":
        i = rng.randrange(len(data) + 1)
        return kind, data[:i] + rng.choice([b"\xff", b"\xe9", b"\xc3", b"\x80\x80", b"\xed\xa0\x80"]) + data[i:]
    if kind == "bom":
        return kind, rng.choice([b"\xef\xbb\xbf", b"\xef\xbb\xbf\xef\xbb\xbf", b"\xff\xfe"]) + data
    if kind == "utf16":
        return kind, text.encode(rng.choice(["utf-16", "utf-16-le", "utf-32"]))
    if kind == "empty":
        return kind, rng.choice([b"", b"\n", b" ", b"\x00"])
    if kind == "delete_line":
        i = rng.randrange(len(lines))
        return kind, "".join(lines[:i] + lines[i + 1:]).encode()
    if kind == "oversize":
        pad = b"#" if fmt != "json" else b" "
        return kind, data + (b"\n" + pad * 70 if fmt != "json" else pad * 71) * (17 * 2 ** 20 // 71)
    if kind == "nul":
        i = rng.randrange(len(data) + 1)
        return kind, data[:i] + b"\x00" * rng.randint(1, 4) + data[i:]
    i, j = rng.randrange(len(lines)), rng.randrange(len(lines))  # swap_lines
    lines[i], lines[j] = lines[j], lines[i]
    return kind, "".join(lines).encode()


def mutate_c3d(rng, data):
    """(kind, bytes) of one mutant of a C3D file: aimed at the header and parameter section
    (where a reader trusts counts and pointers), some at the frames."""
    kind = rng.choice(["flip", "flip", "word", "word", "param_byte", "float", "truncate", "dup_block",
                       "cut_block", "zero", "append", "pointer"])
    b = bytearray(data)
    start = struct.unpack("<H", data[16:18])[0] if data[1] == 0x50 else 2
    params = max(512, (start - 1) * 512)
    if kind == "flip":
        for _ in range(rng.randint(1, 16)):
            i = rng.randrange(params) if rng.random() < 0.8 else rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    elif kind == "word":  # a count or a pointer set to an extreme
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(0, params - 1, 2) if rng.random() < 0.5 else rng.randrange(0, 512 - 1, 2)
            b[i:i + 2] = struct.pack("<H", rng.choice([0, 1, 0x7FFF, 0x8000, 0xFFFF, 255, 256]))
    elif kind == "param_byte":  # a parameter's dimension / length / type byte
        for _ in range(rng.randint(1, 6)):
            i = rng.randrange(512, params)
            b[i] = rng.choice([0, 1, 0x7F, 0x80, 0xFF, 0xFE, 4, 255])
    elif kind == "float":  # samples and float parameters: NaN, inf, huge
        for _ in range(rng.randint(1, 64)):
            i = rng.randrange(0, len(b) - 4, 4)
            b[i:i + 4] = struct.pack("<f", rng.choice([float("nan"), float("inf"), -float("inf"), 3e38, -3e38, 1e-40]))
    elif kind == "truncate":
        b = b[:rng.choice([rng.randrange(params + 512), rng.randrange(len(b))])]
    elif kind == "dup_block":
        i = rng.randrange(0, len(b) - 512, 512) if rng.random() < 0.5 else rng.randrange(params)
        n = rng.choice([512, 1024, rng.randint(1, 600)])
        j = rng.randrange(len(b))
        b[j:j] = b[i:i + n]
    elif kind == "cut_block":
        i = rng.randrange(len(b))
        del b[i:i + rng.choice([512, rng.randint(1, 1000)])]
    elif kind == "zero":
        i = rng.randrange(len(b))
        b[i:i + rng.randint(1, 2048)] = bytes(len(b[i:i + rng.randint(1, 2048)]))
    elif kind == "append":
        b += bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 4096)))
    else:  # header pointers: parameter block, data start, first/last frame, counts
        i = rng.choice([0, 2, 4, 6, 8, 10, 16, 20])
        b[i:i + 2] = struct.pack("<H", rng.choice([0, 1, 2, 3, 0xFFFF, 0x7FFF, len(data) // 512 + 5]))
        if i == 0:
            b[1] = rng.choice([0x50, 0x51, 0x00, 0xFF])
    return kind, bytes(b)


# -- the cases -------------------------------------------------------------------------------------

MYOARM_MUSCLES = None


def _myoarm_muscles():
    from synergist.sim.myoarm import muscle_map as MM

    return tuple(sorted(set(MM.NEIGHBOURS) | set(MM.NEIGHBOURS.values()) | {"DELT1", "BIClong", "TRIlong"}))


def build_cases(root):
    """Every case: (name, kind, argv or a callable, files the error may name)."""
    rng = random.Random(SEED)
    root = Path(root)
    cases = []
    out = root / "out"
    for i in range(COUNTS["c3d_small"]):
        src = SMALL[i % len(SMALL)]
        kind, data = mutate_c3d(rng, src.read_bytes())
        p = root / f"c3d_{i:03d}_{kind}.c3d"
        p.write_bytes(data)
        cases.append((p.name, kind, ["angles", str(p), "--out", str(out / "a")], [p]))
        if i % 3 == 0:
            cases.append((p.name + ":extract", kind, ["extract", str(p), "--channels", "FX1,FY1,FZ1,MX1", "--n", "2",
                                                     "--restarts", "2", "--out", str(out / "e")], [p]))
    for i in range(COUNTS["c3d_pitch"]):
        kind, data = mutate_c3d(rng, PITCH.read_bytes())
        p = root / f"pitch_{i:03d}_{kind}.c3d"
        p.write_bytes(data)
        cases.append((p.name, kind, ["angles", str(p), "--out", str(out / "p")], [p]))
    def mutated_maps(doc, stem, count):
        """(i, path, kind) of ``count`` mutants of ``doc``, JSON and TOML in turn."""
        for i in range(count):
            fmt = "json" if i % 2 == 0 else "toml"
            kind, data = mutate_text(rng, json.dumps(doc, indent=1) if fmt == "json" else _toml(doc), fmt)
            p = root / f"{stem}_{i:03d}_{kind}.{fmt}"
            p.write_bytes(data)
            yield i, p, kind

    for _, p, kind in mutated_maps(MARKER_MAP, "markers", COUNTS["marker_map"]):
        cases.append((p.name, kind, ["angles", str(PITCH), "--markers", str(p), "--out", str(out / "m")], [p, PITCH]))
    empty = root / "empty_targets.c3d"
    empty.write_bytes(b"")
    for i, p, kind in mutated_maps(MUSCLE_MAP, "muscles", COUNTS["muscle_map"]):
        if i % 3 == 0:
            cases.append((p.name, kind, ["simulate", "--model", "myoarm", "--targets", str(empty), "--emg", str(empty),
                                         "--muscle-map", str(p), "--out", str(out / "s.json")], [p, empty]))
        cases.append((p.name + ":build", kind, ("muscle_map", str(p)), [p]))
    for name in TRIAL_FILES:
        (root / name).write_bytes(b"")
    for i in range(COUNTS["manifest"]):
        fmt = "csv" if i % 2 == 0 else "toml"
        kind, data = mutate_text(rng, MANIFEST_CSV if fmt == "csv" else MANIFEST_TOML, fmt)
        p = root / f"manifest_{i:03d}_{kind}.{fmt}"
        p.write_bytes(data)
        cases.append((p.name, kind, ["study", str(p), "--out", str(out / f"st{i}"), "--no-plots", "--workers", "1",
                                     "--restarts", "1"], [p] + [root / n for n in TRIAL_FILES]))
    return cases


def _run_case(argv):
    """(exit code, stderr) of one case, in this process."""
    from synergist.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        if isinstance(argv, tuple):  # the library call the map option makes, on MyoArm's muscles
            from synergist.errors import SynergistError
            from synergist.sim.myoarm import muscle_map as MM

            try:
                MM.build(["Delt_ant", "MyChannel", "Biceps", "Trap_sup"], _myoarm_muscles(), argv[1])
                return 0, ""
            except SynergistError as exc:
                return 1, f"synergist simulate: error: {exc}\n"
            except Exception as exc:  # an internal error
                return 3, f"internal error: {type(exc).__name__}: {exc}\n"
        rc = main(list(argv))
    return rc, err.getvalue()


@contextlib.contextmanager
def _no_plot(active):
    """The marker-map cases test the map, not the figure (90 % of an ``angles`` run): angles.png
    is a placeholder there; the pitch mutants draw the real one."""
    if not active:
        yield
        return
    from synergist.analysis.angles import files

    real = files.write_png
    files.write_png = lambda ja, path: (Path(path).write_bytes(b"\x89PNG"), str(path))[1]
    try:
        yield
    finally:
        files.write_png = real


def child(out_path, root, only=None):
    """Run every case; one JSON line per case to ``out_path``, then the peak memory."""
    import warnings

    warnings.simplefilter("default")
    for verb in ("angles", "extract", "study", "simulate"):  # imports (seconds) are not a case's time
        _run_case([verb, "--help"])
    import matplotlib.backends.backend_agg  # noqa: F401  (angles.png)
    import synergist.analysis.angles  # noqa: F401
    import synergist.analysis.study.analysis  # noqa: F401
    t_all = time.perf_counter()
    with open(out_path, "w") as out:
        for name, kind, argv, files in build_cases(root):
            if only and name != only:
                continue
            print(name, flush=True)
            t0 = time.perf_counter()
            with _no_plot(name.startswith("markers_")):
                rc, err = _run_case(argv)
            out.write(json.dumps({"name": name, "kind": kind, "rc": rc, "err": err[:3000],
                                  "longest_line": max((len(ln) for ln in err.splitlines()), default=0),
                                  "seconds": time.perf_counter() - t0, "peak_mb": _hwm_mb(),
                                  "files": [str(f) for f in files]}) + "\n")
            out.flush()
        out.write(json.dumps({"peak_mb": _hwm_mb(), "seconds": time.perf_counter() - t_all}) + "\n")


def _hwm_mb():
    """This process's own peak RSS (VmHWM; ru_maxrss would carry over a forking parent's peak)."""
    with open("/proc/self/status") as f:
        return [int(ln.split()[1]) for ln in f if ln.startswith("VmHWM:")][0] / 1024


@pytest.mark.skipif(not PITCH.is_file() or not all(p.is_file() for p in SMALL), reason="shared C3D files not found")
def test_fuzz_inputs_no_internal_error_no_hang_no_blowup(tmp_path):
    report = tmp_path / "fuzz.jsonl"
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, __file__, "--child", str(report), str(tmp_path)],
                              capture_output=True, text=True, timeout=BUDGET_S + 15)
    except subprocess.TimeoutExpired as exc:  # a hang: name the case that was running
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        pytest.fail(f"seed {SEED}: the fuzz ran past {BUDGET_S + 15:.0f} s; running: {out.strip().splitlines()[-1:]}")
    wall = time.perf_counter() - t0
    rows = [json.loads(ln) for ln in report.read_text().splitlines()] if report.exists() else []
    assert proc.returncode == 0, (proc.stderr[-3000:], proc.stdout.strip().splitlines()[-1:])
    summary = rows.pop()
    print(f"fuzz seed {SEED}: {len(rows)} cases, {summary['seconds']:.1f} s ({wall:.1f} s with start-up), "
          f"peak {summary['peak_mb']:.0f} MB, exit codes "
          f"{ {rc: sum(r['rc'] == rc for r in rows) for rc in sorted({r['rc'] for r in rows})} }")
    groups = {}
    for r in rows:
        g = groups.setdefault(r["name"].split("_")[0] + (":" + r["name"].split(":")[1] if ":" in r["name"] else ""),
                              [0, 0.0])
        g[0] += 1
        g[1] += r["seconds"]
    print("  " + ", ".join(f"{k} {n} cases {t:.1f} s" for k, (n, t) in groups.items()))
    bad = []
    for r in rows:
        errors = [ln for ln in r["err"].splitlines() if ln.strip() and ": warning: " not in ln]
        for w in (ln for ln in r["err"].splitlines() if ": warning: " in ln):
            if not any(f in w for f in r["files"]):
                bad.append(f"{r['name']} ({r['kind']}): a warning that names no file: {w[:300]}")
        if r["rc"] not in (0, 1):
            bad.append(f"{r['name']} ({r['kind']}): exit {r['rc']}: {r['err'].strip()[-300:]}")
        elif r["rc"] == 1 and (len(errors) != 1 or not any(f in errors[0] for f in r["files"])):
            bad.append(f"{r['name']} ({r['kind']}): not one line naming the file: {errors!r:.300}")
        if r["longest_line"] > MESSAGE_CHARS:
            bad.append(f"{r['name']} ({r['kind']}): a message line of {r['longest_line']} characters")
        if r["seconds"] >= CASE_LIMIT_S:
            bad.append(f"{r['name']} ({r['kind']}): {r['seconds']:.1f} s")
    assert not bad, f"seed {SEED}: " + "\n".join(bad)
    assert len(rows) >= 650
    assert summary["peak_mb"] < PEAK_MB, summary
    assert summary["seconds"] < BUDGET_S, summary


if __name__ == "__main__" and len(sys.argv) >= 4 and sys.argv[1] == "--child":
    child(sys.argv[2], sys.argv[3], only=sys.argv[5] if len(sys.argv) > 5 and sys.argv[4] == "--only" else None)
