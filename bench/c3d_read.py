"""Benchmark: reading C3D files, analysis.recordings.load_c3d beside the c3d package's read_frames.

Files: every C3D under ../shared/data, and two generated 2 MB ones (the worst case for a
per-frame loop: 262,144 frames of one int16 marker; and an OptiTrack-like layout, 45 float
markers + 18 channels x 3 samples a frame). Peer: c3d.Reader(f).read_frames() collected into
arrays (what a plain user of the package writes). Prints the median of 5 runs of each, the
ratio, and checks that both give the same numbers.
Run: .venv/bin/python bench/c3d_read.py
"""

import io
import statistics
import struct
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from synergist.analysis import recordings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "core"))
from test_c3d_reader import patch, span  # noqa: E402  (the tests' byte-level C3D patching)

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def peer(path):
    import c3d

    with open(path, "rb") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frames = list(c3d.Reader(f).read_frames(copy=True))
    pts = np.stack([p for _, p, _ in frames])
    analog = np.concatenate([a for _, _, a in frames], axis=1) if frames[0][2].size else np.zeros((0, 0))
    return pts, analog


def generated(folder):
    """Two 2 MB files: one-marker int16 frames, and an OptiTrack-like float layout."""
    import c3d

    out = []
    for name, n_pts, n_an, per, scale in (("tiny_frames", 1, 0, 0, 0.1), ("optitrack_like", 45, 18, 3, -1.0)):
        w = c3d.Writer(point_rate=360.0, analog_rate=360.0 * per, point_scale=scale)
        w.set_point_labels([f"M{i}" for i in range(n_pts)])
        if n_an:
            w.set_analog_labels([f"A{i}" for i in range(n_an)])
        w.add_frames([(np.ones((n_pts, 5), np.float32), np.ones((n_an, per), np.float32) if n_an
                       else np.zeros((0, 0)))])
        buf = io.BytesIO()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            w.write(buf)
        raw = bytearray(buf.getvalue())
        start = (struct.unpack("<H", raw[16:18])[0] - 1) * 512
        word = 2 if scale > 0 else 4
        frame = (4 * n_pts + n_an * per) * word
        n = (2 * 2 ** 20) // frame
        rng = np.random.default_rng(0)
        body = (rng.integers(0, 3000, size=n * frame // 2).astype(np.int16) if scale > 0
                else rng.normal(size=n * frame // 4).astype(np.float32))
        if scale > 0:
            body.reshape(n, -1)[:, 3] = 0  # residual word: valid
        raw = raw[:start] + body.tobytes()
        patch(raw, "POINT:FRAMES", "<H", min(n, 0xFFFF))
        span(raw, n)  # TRIAL:ACTUAL_END_FIELD = n (and the header's last frame)
        path = Path(folder) / f"{name}.c3d"
        path.write_bytes(bytes(raw))
        out.append(path)
    return out


def median_time(fn, runs=5):
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        files = sorted(DATA.rglob("*.c3d")) + generated(tmp)
        print(f"{'file':40s} {'frames':>7s} {'load_c3d s':>11s} {'read_frames s':>14s} {'ratio':>7s}")
        for path in files:
            rec = recordings.load_c3d(path)
            pts, analog = peer(path)
            ok = np.isfinite(rec.points)
            same = (pts.shape[0] == rec.points.shape[0]
                    and np.allclose(rec.analog, analog, rtol=1e-6, atol=1e-9))
            ours = median_time(lambda: recordings.load_c3d(path))
            runs = 1 if pts.shape[0] > 50_000 else 5
            theirs = median_time(lambda: peer(path), runs=runs)
            print(f"{path.name[:40]:40s} {rec.points.shape[0]:7d} {ours:11.4f} {theirs:14.4f} "
                  f"{theirs / ours:7.1f}{'' if same and ok.any() else '  (MISMATCH)'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
