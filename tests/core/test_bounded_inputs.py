"""Crafted inputs that lie about their size fail with one line, fast and in little memory.

Each file is built here (in tmp_path) and read in a fresh Python process, which reports the
seconds each read took and its peak resident memory (VmHWM of /proc/self/status), so what
is measured is the reader's own cost: at most 5 s per file and 500 MB for the whole process.
"""

import io
import json
import struct
import subprocess
import sys
import warnings

import numpy as np

CHILD = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
from synergist.analysis import recordings
from synergist.errors import SynergistError
out = []
for path in sys.argv[1:]:
    t0 = time.perf_counter()
    frames = None
    try:
        rec = recordings.load(path)
        frames = rec.points.shape[0]
        msg = None
    except SynergistError as exc:
        msg = str(exc)
    out.append({"path": path, "error": msg, "frames": frames, "seconds": time.perf_counter() - t0})
# VmHWM: this process's own peak RSS (ru_maxrss would carry over the forking parent's peak: a
# pytest process that has imported bpy is 800+ MB before this child reads anything).
hwm_kb = [int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:")][0]
print(json.dumps({"reads": out, "peak_mb": hwm_kb / 1024}))
"""


def _c3d_bytes(n_frames=10, point_scale=-1.0):
    import c3d

    w = c3d.Writer(point_rate=100.0, analog_rate=0.0, point_scale=point_scale)
    w.set_point_labels(["M0"])
    w.add_frames([(np.ones((1, 5), np.float32), np.zeros((0, 0)))] * n_frames)
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        w.write(buf)
    return bytearray(buf.getvalue())


def _param(raw, group, name):
    """Offset of a parameter's data (a minimal walk of an Intel parameter section)."""
    pos, groups = (raw[0] - 1) * 512 + 4, {}
    while True:
        n, gid = struct.unpack("bb", raw[pos:pos + 2])
        nm = raw[pos + 2:pos + 2 + abs(n)].decode()
        nxt = pos + 2 + abs(n)
        (offset,) = struct.unpack("<h", raw[nxt:nxt + 2])
        if gid < 0:
            groups[-gid] = nm
        elif groups.get(gid) == group and nm == name:
            return nxt + 4 + raw[nxt + 3]
        pos = nxt + offset


def test_crafted_inputs_fail_in_one_line_fast_and_small(tmp_path):
    # 1. ~2 MB C3D: zero-width frames (0 markers, 0 analog) and an end field of 0xFFFF 0xFFFF,
    #    which a frame loop would walk 4.3e9 times.
    raw = _c3d_bytes()
    off = _param(raw, "POINT", "USED")
    raw[off:off + 2] = struct.pack("<H", 0)
    raw[2:4] = struct.pack("<H", 0)  # header point count
    raw[8:10] = struct.pack("<H", 0xFFFF)  # header last frame
    off = _param(raw, "TRIAL", "ACTUAL_END_FIELD")
    raw[off:off + 4] = struct.pack("<HH", 0xFFFF, 0xFFFF)
    raw += bytes(2 * 2 ** 20 - len(raw))
    zero_width = tmp_path / "zero_width.c3d"
    zero_width.write_bytes(bytes(raw))
    # 2. A sparse 2 GiB CSV (no disk used): a header line and then NUL bytes.
    sparse = tmp_path / "sparse.csv"
    with open(sparse, "wb") as f:
        f.write(b"time,Biceps\n")
        f.truncate(2 * 2 ** 30)
    # 3. A C3D whose header and POINT:DATA_START both say the data start in block 1, the header.
    raw = _c3d_bytes(n_frames=2000)
    raw[16:18] = struct.pack("<H", 1)
    off = _param(raw, "POINT", "DATA_START")
    raw[off:off + 2] = struct.pack("<H", 1)
    into_header = tmp_path / "into_header.c3d"
    into_header.write_bytes(bytes(raw))
    # 4. A 3 MB CSV without a line break (a reader that reads whole lines would hold it all).
    one_line = tmp_path / "one_line.csv"
    one_line.write_bytes(b"time," + b"1" * (3 * 2 ** 20))
    # 5. A small C3D whose header claims 65535 frames of 4000 markers (about 1 GB of samples).
    raw = _c3d_bytes()
    off = _param(raw, "POINT", "USED")
    raw[off:off + 2] = struct.pack("<H", 4000)
    raw[2:4] = struct.pack("<H", 4000)
    raw[8:10] = struct.pack("<H", 0xFFFF)
    off = _param(raw, "POINT", "FRAMES")
    raw[off:off + 2] = struct.pack("<H", 0xFFFF)
    off = _param(raw, "TRIAL", "ACTUAL_END_FIELD")
    raw[off:off + 4] = struct.pack("<HH", 0xFFFF, 0)
    claims = tmp_path / "claims.c3d"
    claims.write_bytes(bytes(raw))

    # 6. A valid 2 MB C3D of the smallest frames (one int16 marker, 8 bytes): 262144 frames,
    #    counted by TRIAL:ACTUAL_END_FIELD (the header's 16 bits stop at 65535). It must be read.
    raw = _c3d_bytes(n_frames=1, point_scale=0.1)
    start = (struct.unpack("<H", raw[16:18])[0] - 1) * 512
    n = 2 ** 18
    frames = np.zeros((n, 4), np.int16)
    frames[:, 0] = np.arange(n) % 30000
    raw = raw[:start] + frames.tobytes()
    raw[8:10] = struct.pack("<H", 0xFFFF)
    off = _param(raw, "POINT", "FRAMES")
    raw[off:off + 2] = struct.pack("<H", 0xFFFF)
    off = _param(raw, "TRIAL", "ACTUAL_END_FIELD")
    raw[off:off + 4] = struct.pack("<HH", n % 65536, n // 65536)
    tiny = tmp_path / "tiny_frames.c3d"
    tiny.write_bytes(bytes(raw))

    files = [zero_width, sparse, into_header, one_line, claims, tiny]
    proc = subprocess.run([sys.executable, "-c", CHILD, *map(str, files)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    expected = {"zero_width.c3d": "a frame holds no data", "sparse.csv": "2048 MiB is more than the 256 MiB",
                "into_header.c3d": "data start (block 1) points into the header",
                "one_line.csv": "line 1 is longer than", "claims.c3d": "truncated C3D file: 0 of 65535 frames"}
    for read in report["reads"]:
        name = read["path"].rsplit("/", 1)[-1]
        assert read["seconds"] < 5.0, (name, read["seconds"])
        if name == "tiny_frames.c3d":
            assert read["error"] is None and read["frames"] == 2 ** 18, read
            continue
        assert read["error"] is not None, name
        assert read["error"].startswith(read["path"]) and "\n" not in read["error"], read["error"]
        assert expected[name] in read["error"], read["error"]
    assert report["peak_mb"] < 500, report


MAP_CHILD = r"""
import json, sys, time
from synergist.cli import main
import contextlib, io
out = []
for argv in json.loads(sys.argv[1]):
    t0 = time.perf_counter()
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    out.append({"argv": argv, "rc": rc, "err": err.getvalue(), "seconds": time.perf_counter() - t0})
with open("/proc/self/status") as f:
    hwm_kb = [int(line.split()[1]) for line in f if line.startswith("VmHWM:")][0]
print(json.dumps({"runs": out, "peak_mb": hwm_kb / 1024}))
"""


def test_maps_and_manifests_are_bounded_typed_and_refused_in_one_line(tmp_path):
    """analysis.bounded_input through the verbs: deep nesting, 100k-digit numbers, wrong types,
    non-UTF-8 and a million trials are one-line refusals (exit 1), fast and in little memory."""
    from pathlib import Path

    pitch = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real-throws" / \
        "001002_003132_72_216_001_FF_924.c3d"
    files = {
        "deep.json": "[" * 100_000 + "]" * 100_000,
        "digits.json": '{"thorax": ' + "9" * 100_000 + "}",
        "deep.toml": "a = " + "[" * 100_000 + "]" * 100_000,
        "deep_tables.toml": "a = " + "{b = " * 5000 + "1" + "}" * 5000,
        "dotted.toml": "a" + ".a" * 100_000 + " = 1",
        "digits.toml": "a = " + "9" * 100_000,
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "latin.json").write_bytes(b'{"thorax": {"C7": "caf\xe9"}}')
    argvs = [["angles", str(pitch), "--markers", str(tmp_path / n), "--out", str(tmp_path / "o")]
             for n in list(files) + ["latin.json"]]
    (tmp_path / "t.c3d").write_bytes(b"")
    head = "[study]\nmuscles = ['A']\n[[subject]]\nname = 'S'\nheight_m = {h}\n"
    trial = "[[trial]]\nfile = 't.c3d'\nsubject = 'S'\ncondition = 'x'\n"
    manifests = {"million.toml": head.format(h=1.7) + trial * 1_000_000,  # 45 MB: over 16 MiB
                 "rows.toml": head.format(h=1.7) + "[[trial]]\n" * 1_500_000,  # 15 MB of empty trials
                 "huge_height.toml": head.format(h="1e308") + trial * 4,
                 "tiny_height.toml": head.format(h="1e-300") + trial * 4,
                 "text_height.toml": head.format(h='"1.7"') + trial * 4,
                 "deep_manifest.toml": head.format(h=1.7) + "x = " + "[" * 50_000 + "]" * 50_000}
    for name, text in manifests.items():
        (tmp_path / name).write_text(text)
    argvs += [["study", str(tmp_path / n), "--out", str(tmp_path / "s"), "--no-plots"] for n in manifests]
    proc = subprocess.run([sys.executable, "-c", MAP_CHILD, json.dumps(argvs)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    for run in report["runs"]:
        err = run["err"].strip()
        named = run["argv"][3] if run["argv"][0] == "angles" else run["argv"][1]
        assert run["rc"] == 1 and err.count("\n") == 0 and named in err and len(err) < 500, (run["argv"][:4], err)
        assert run["seconds"] < 5.0, (named, run["seconds"])
    errs = {Path(r["argv"][3] if r["argv"][0] == "angles" else r["argv"][1]).name + ":" + r["argv"][0]: r["err"]
            for r in report["runs"]}
    assert "nested deeper than 16 levels" in errs["deep.json:angles"]
    assert "a number of 100000 characters" in errs["digits.json:angles"]
    assert "byte 0xe9 is not UTF-8" in errs["latin.json:angles"]
    assert "more than the 16.0 MiB allowed" in errs["million.toml:study"]
    assert "more than 100000 rows" in errs["rows.toml:study"]
    assert "height_m 1e+308 is outside 0.5..2.5 m" in errs["huge_height.toml:study"]
    assert "height_m 1e-300 is outside 0.5..2.5 m" in errs["tiny_height.toml:study"]
    assert "height_m '1.7' is not a number" in errs["text_height.toml:study"]
    assert report["peak_mb"] < 500, report["peak_mb"]
