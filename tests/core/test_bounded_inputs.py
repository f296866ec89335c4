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
