"""Guarded C3D reading (analysis/c3d_reader.py): every shared file opens, real exporters' quirks,
crafted files that lie about their sizes.

Crafted files are written by the ``c3d`` package's Writer and then patched in place: the small
walker below finds a parameter's bytes so a test can make the file say something else.
"""

import io
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

from synergist.analysis import c3d_reader, emg_channels, recordings
from synergist.errors import Cancelled, SynergistError

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
ALL_C3D = sorted(DATA.rglob("*.c3d"))


# ----------------------------------------------------------------------------- crafting
def write_c3d(n_frames=375, n_points=3, analog=("Biceps", "Triceps"), point_rate=100.0, per_frame=2,
              point_labels=None, point_units="mm  ", seed=0):
    """Bytes of a small float C3D (markers in ``point_units``, analog channels in V)."""
    import c3d

    rng = np.random.default_rng(seed)
    w = c3d.Writer(point_rate=point_rate, analog_rate=point_rate * per_frame if analog else 0.0,
                   point_units=point_units)
    w.set_point_labels(list(point_labels or [f"M{i}" for i in range(n_points)]))
    if analog:
        w.set_analog_labels(list(analog))
    frames = []
    for k in range(n_frames):
        pts = np.zeros((n_points, 5), np.float32)
        pts[:, :3] = 100.0 * (k + 1) + np.arange(n_points)[:, None] + np.arange(3)[None, :] / 10
        an = rng.normal(size=(len(analog), per_frame)).astype(np.float32) if analog else np.zeros((0, 0))
        frames.append((pts, an))
    w.add_frames(frames)
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        w.write(buf)
    return bytearray(buf.getvalue())


def params(raw):
    """{"GROUP:NAME": offset of the data} of an Intel C3D's parameter section."""
    pos = (raw[0] - 1) * 512 + 4
    groups, found = {}, {}
    while pos < len(raw):
        n, gid = struct.unpack("bb", raw[pos:pos + 2])
        if n == 0 or gid == 0:
            break
        name = raw[pos + 2:pos + 2 + abs(n)].decode()
        nxt = pos + 2 + abs(n)
        (offset,) = struct.unpack("<h", raw[nxt:nxt + 2])
        if gid < 0:
            groups[-gid] = name
        else:
            ndim = raw[nxt + 3]
            found[(gid, name)] = nxt + 4 + ndim
        if offset == 0:
            break
        pos = nxt + offset
    return {f"{groups[g]}:{nm}": v for (g, nm), v in found.items()}


def patch(raw, key, fmt, *values):
    off = params(raw)[key]
    raw[off:off + struct.calcsize(fmt)] = struct.pack(fmt, *values)


def header(raw, field, value):
    """Patch a header word: first_frame, last_frame, data_block, point_count."""
    off = {"point_count": 2, "analog_count": 4, "first_frame": 6, "last_frame": 8, "data_block": 16}[field]
    raw[off:off + 2] = struct.pack("<H", value)


def span(raw, last, first=None):
    """Set the last frame (and, given, the first) in the header (16 bits, saturated) and in
    TRIAL:ACTUAL_END_FIELD / ACTUAL_START_FIELD (32 bits: low word, high word)."""
    if first is not None:
        header(raw, "first_frame", first)
        patch(raw, "TRIAL:ACTUAL_START_FIELD", "<HH", first % 65536, first // 65536)
    header(raw, "last_frame", min(last, 0xFFFF))
    patch(raw, "TRIAL:ACTUAL_END_FIELD", "<HH", last % 65536, last // 65536)


def save(tmp_path, raw, name="f.c3d"):
    p = tmp_path / name
    p.write_bytes(bytes(raw))
    return p


# ----------------------------------------------------------------------------- shared files
def test_every_shared_c3d_opens():
    assert len(ALL_C3D) >= 13, ALL_C3D  # sample01 x6, sample08 x4, real, two real throws
    for path in ALL_C3D:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # none of them may need a warning either
            rec = recordings.load_c3d(path)
        n = rec.points.shape[0]
        assert n > 100 and rec.point_units == "m", path.name
        assert rec.analog.shape[1] == n * int(round(rec.analog_rate / rec.point_rate)), path.name
        assert np.isfinite(rec.analog).all() and rec.point_rate >= 50, path.name
        assert all(lab and "\x00" not in lab for lab in rec.point_labels + rec.analog_labels), path.name


def test_real_throws_nul_padded_metres_and_force_plates():
    for name, frames in (("000870_003252_74_195_002_FF_808.c3d", 747), ("001002_003132_72_216_001_FF_924.c3d", 607)):
        rec = recordings.load_c3d(DATA / "real-throws" / name)
        assert rec.point_units_file == "m" and rec.point_units == "m"
        assert rec.points.shape == (frames, 45, 3) and rec.point_rate == 360.0 and rec.analog_rate == 1080.0
        # Metres kept as metres: C7 of a standing pitcher is 1.2..1.9 m up (+z up in this lab).
        assert 1.2 < np.nanmedian(rec.marker("C7")[:, 2]) < 1.9
        assert rec.force_plate_labels == [f"{c}{p}" for p in (1, 2, 3) for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
        assert rec.analog_units[:4] == ["N", "N", "N", "N m"]


def _claim_param_blocks(src, blocks, dst):
    """A copy of ``src`` whose parameter section claims ``blocks`` blocks (the BTK sample
    ADemo1_rewrite_c3d_pc_float.c3d claims 34 with its data at block 9)."""
    raw = bytearray(src.read_bytes())
    raw[(raw[0] - 1) * 512 + 2] = blocks
    dst.write_bytes(bytes(raw))
    return dst


@pytest.mark.parametrize("path", ALL_C3D, ids=lambda p: p.name)
def test_a_parameter_count_past_the_data_start_reads_like_the_reference_readers(tmp_path, path):
    import c3d

    raw = path.read_bytes()
    data_block = c3d.Reader(io.BytesIO(raw)).header.data_block
    blocks = (data_block - raw[0]) + 25  # well past the data start
    bad = _claim_param_blocks(path, blocks, tmp_path / path.name)
    with pytest.warns(c3d_reader.C3DWarning, match=rf"claims {blocks} blocks, past the data start \(block {data_block}\)"):
        rec = recordings.load_c3d(bad)
    ref = recordings.load_c3d(path)
    np.testing.assert_array_equal(np.nan_to_num(rec.points, nan=-1.0), np.nan_to_num(ref.points, nan=-1.0))
    np.testing.assert_array_equal(rec.analog, ref.analog)
    assert rec.point_labels == ref.point_labels and rec.analog_labels == ref.analog_labels
    assert sum(1 for _ in c3d.Reader(open(bad, "rb")).read_frames()) == rec.points.shape[0]  # the package agrees


def test_a_parameter_count_past_the_data_start_is_refused_when_the_data_disagree(tmp_path):
    src = DATA / "real-throws" / "001002_003132_72_216_001_FF_924.c3d"
    bad = bytearray(_claim_param_blocks(src, 34, tmp_path / "a.c3d").read_bytes())
    (tmp_path / "b.c3d").write_bytes(bytes(bad[:-4 * 512]))  # frames missing at the end
    with pytest.raises(SynergistError, match=r"b\.c3d: .*(claims 34 blocks|truncated)"):
        recordings.load_c3d(tmp_path / "b.c3d")


def test_the_btk_style_file_extracts(tmp_path, capfd):
    from synergist import cli

    bad = _claim_param_blocks(DATA / "real" / "markers_analogs.c3d", 40, tmp_path / "btk_style.c3d")
    rc = cli.main(["extract", str(bad), "--n", "2", "--restarts", "2", "--out", str(tmp_path / "out")])
    assert rc == 0 and (tmp_path / "out" / "synergies.json").is_file()
    cap = capfd.readouterr()
    err = cap.out + cap.err
    assert f"synergist extract: warning: {bad}: the parameter section claims 40 blocks" in err


# ----------------------------------------------------------------------------- real quirks
def test_frame_counts_that_disagree_read_what_the_file_holds(tmp_path):
    raw = write_c3d(n_frames=375)
    span(raw, 376)  # the header says 376, POINT:FRAMES and the data say 375
    with pytest.warns(c3d_reader.C3DWarning, match=r"the header 376.*POINT:FRAMES 375.*read 375 frames"):
        rec = recordings.load_c3d(save(tmp_path, raw))
    assert rec.points.shape == (375, 3, 3) and rec.analog.shape == (2, 750)
    # the last frame read is the last frame written (frame k holds 100 (k + 1) mm)
    assert rec.points[-1, 0, 0] == pytest.approx(0.1 * 375)


def test_truncated_file_is_an_error(tmp_path):
    raw = write_c3d(n_frames=375)
    path = save(tmp_path, raw[: len(raw) - 512 * 8])
    with pytest.raises(SynergistError, match=r"f\.c3d: truncated C3D file: \d+ of 375 frames"):
        recordings.load_c3d(path)


def test_first_frame_zero(tmp_path):
    raw = write_c3d(n_frames=375)
    span(raw, 374, first=0)
    # POINT:FRAMES stays 375: the c3d package would read it as the last frame (376 frames).
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = recordings.load_c3d(save(tmp_path, raw))
    assert rec.first_frame == 0 and rec.t0_s == 0.0 and rec.points.shape[0] == 375


def test_first_frame_zero_with_a_last_frame_index(tmp_path):
    """Header frames 0..375 (376 by last - first + 1) while POINT:FRAMES and the data say 375."""
    raw = write_c3d(n_frames=375)
    span(raw, 375, first=0)
    with pytest.warns(c3d_reader.C3DWarning, match=r"the header 376, POINT:FRAMES 375.*holds 375: read 375"):
        rec = recordings.load_c3d(save(tmp_path, raw))
    assert rec.points.shape[0] == 375 and rec.first_frame == 0
    assert rec.points[-1, 0, 0] == pytest.approx(0.1 * 375)


@pytest.mark.parametrize("unit, scale", [("cm\x00\x00", 0.01), ("m\x00\x00\x00", 1.0), (" mm ", 0.001),
                                         ("MM", 0.001)])
def test_marker_units_to_metres(tmp_path, unit, scale):
    rec = recordings.load_c3d(save(tmp_path, write_c3d(n_frames=20, point_units=unit)))
    assert rec.point_units == "m"
    assert rec.points[0, 0, 0] == pytest.approx(100.0 * scale)


def test_unknown_marker_unit_is_kept_with_a_warning(tmp_path):
    with pytest.warns(c3d_reader.C3DWarning, match="unknown marker unit 'in'"):
        rec = recordings.load_c3d(save(tmp_path, write_c3d(n_frames=20, point_units="in  ")))
    assert rec.point_units == "in" and rec.points[0, 0, 0] == pytest.approx(100.0)


def test_padded_labels_and_subject_prefixes(tmp_path):
    labels = ["Skeleton_001_C7\x00\x00", "Skeleton_001_CLAV", "Skeleton_001_RSHO"]
    raw = write_c3d(n_frames=20, point_labels=labels, analog=("Biceps\x00\x00", " Triceps"))
    rec = recordings.load_c3d(save(tmp_path, raw))
    assert rec.point_labels == ["Skeleton_001_C7", "Skeleton_001_CLAV", "Skeleton_001_RSHO"]  # shown with it
    assert rec.marker_names == ["C7", "CLAV", "RSHO"]  # matched without it
    assert np.array_equal(rec.marker("RSHO"), rec.points[:, 2]) and rec.marker_index("skeleton_001_clav") == 1
    assert rec.analog_labels == ["Biceps", "Triceps"]
    with pytest.raises(SynergistError, match="no marker is named 'T10'"):
        rec.marker("T10")


@pytest.mark.parametrize("rate, per", [(360.0, 3), (250.0, 4), (120.0, 10), (30.0, 1)])
def test_any_marker_rate_and_whole_analog_multiples(tmp_path, rate, per):
    rec = recordings.load_c3d(save(tmp_path, write_c3d(n_frames=30, point_rate=rate, per_frame=per)))
    assert rec.point_rate == rate and rec.analog_rate == rate * per and rec.analog.shape == (2, 30 * per)


def _set_rates(raw, point_rate, analog_rate):
    patch(raw, "POINT:RATE", "<f", point_rate)
    raw[20:24] = struct.pack("<f", point_rate)
    patch(raw, "ANALOG:RATE", "<f", analog_rate)


@pytest.mark.parametrize("point_rate, analog_rate, msg", [
    (100.0, 250.0, r"analog rate 250 Hz is not a whole multiple of the marker rate 100 Hz"),
    (0.0, 0.0, r"marker rate 0 Hz is outside 1 Hz\.\.100000 Hz"),
    (1e6, 2e6, "marker rate 1e\\+06 Hz is outside"),
    (float("nan"), 200.0, "marker rate nan Hz"),
    (100.0, 1e6, r"analog rate 1e\+06 Hz is outside"),
])
def test_rates_out_of_range(tmp_path, point_rate, analog_rate, msg):
    raw = write_c3d(n_frames=20)
    _set_rates(raw, point_rate, analog_rate)
    with pytest.raises(SynergistError, match=msg) as err:
        recordings.load_c3d(save(tmp_path, raw))
    assert "\n" not in str(err.value)


def test_header_and_parameters_that_disagree(tmp_path):
    raw = write_c3d(n_frames=20)
    raw[20:24] = struct.pack("<f", 99.0)  # the header's frame rate; POINT:RATE stays 100
    with pytest.warns(c3d_reader.C3DWarning, match=r"frame rate 99 Hz differs from POINT:RATE 100 Hz"):
        rec = recordings.load_c3d(save(tmp_path, raw))
    assert rec.point_rate == 100.0 and rec.analog_rate == 200.0
    raw = write_c3d(n_frames=20)
    header(raw, "point_count", 4)  # POINT:USED says 3: the frame layout is ambiguous
    with pytest.raises(SynergistError, match=r"inconsistent point count: the header says 4, POINT:USED 3"):
        recordings.load_c3d(save(tmp_path, raw))
    raw = write_c3d(n_frames=20)
    header(raw, "analog_count", 3)  # 2 channels x 2 samples = 4 words
    with pytest.raises(SynergistError, match=r"inconsistent analog count: the header says 3 words"):
        recordings.load_c3d(save(tmp_path, raw))


def test_header_pointing_into_itself(tmp_path):
    raw = write_c3d(n_frames=50)
    both = bytearray(raw)
    header(both, "data_block", 1)
    patch(both, "POINT:DATA_START", "<H", 1)
    with pytest.raises(SynergistError, match=r"data start \(block 1\) points into the header"):
        recordings.load_c3d(save(tmp_path, both))
    into_params = bytearray(raw)
    header(into_params, "data_block", 2)
    patch(into_params, "POINT:DATA_START", "<H", 2)
    with pytest.raises(SynergistError, match=r"data start \(block 2\) points into the header or the parameter"):
        recordings.load_c3d(save(tmp_path, into_params))
    # header and POINT:DATA_START disagree: the c3d package's warning becomes the error
    only_header = bytearray(raw)
    header(only_header, "data_block", 1)
    with pytest.raises(SynergistError, match="inconsistent data block"):
        recordings.load_c3d(save(tmp_path, only_header))


def test_zero_width_frames_and_huge_end_field(tmp_path):
    raw = write_c3d(n_frames=10, n_points=1, analog=())
    patch(raw, "POINT:USED", "<H", 0)
    header(raw, "point_count", 0)
    span(raw, 0xFFFFFFFF)
    raw += bytes(2 * 2 ** 20 - len(raw))
    with pytest.raises(SynergistError, match="a frame holds no data"):
        recordings.load_c3d(save(tmp_path, raw))


def test_huge_end_field_reads_only_what_is_there(tmp_path):
    raw = write_c3d(n_frames=10, n_points=1, analog=())
    span(raw, 0xFFFFFFFF)
    raw += bytes(2 * 2 ** 20 - len(raw))  # 2 MB of zeros after the 10 real frames
    with pytest.warns(c3d_reader.C3DWarning, match="frame counts disagree"):
        rec = recordings.load_c3d(save(tmp_path, raw))
    assert rec.points.shape == (10, 1, 3)


def test_sizes_checked_before_reading(tmp_path):
    raw = write_c3d(n_frames=50)
    patch(raw, "POINT:USED", "<H", 4000)  # 4000 markers x 50 frames do not fit in the file
    header(raw, "point_count", 4000)
    with pytest.raises(SynergistError, match=r"truncated C3D file: 0 of 50 frames|holds no frames"):
        recordings.load_c3d(save(tmp_path, raw))
    big = tmp_path / "big.c3d"
    with open(big, "wb") as f:
        f.write(bytes(write_c3d(n_frames=5)))
        f.truncate(c3d_reader.MAX_BYTES + 1)
    with pytest.raises(SynergistError, match=r"big\.c3d: 512 MiB is more than the 512 MiB"):
        recordings.load_c3d(big)
    cut = write_c3d(n_frames=5)[:600]
    with pytest.raises(SynergistError, match="corrupt C3D file: the parameter section ends"):
        recordings.load_c3d(save(tmp_path, cut))


def test_progress_and_cancel(tmp_path, monkeypatch):
    monkeypatch.setattr(c3d_reader, "CHUNK_BYTES", 16 * 1000)  # 1000 one-marker float frames a block
    path = save(tmp_path, write_c3d(n_frames=3000, n_points=1, analog=()))
    seen = []
    rec = recordings.load_c3d(path, progress=seen.append)
    assert rec.points.shape[0] == 3000 and seen == pytest.approx([1 / 3, 2 / 3, 1.0])

    def cancel(fraction):
        raise Cancelled()

    with pytest.raises(Cancelled):
        recordings.load(path, progress=cancel)


@pytest.mark.parametrize("path", ALL_C3D, ids=lambda p: p.name)
def test_block_decoding_equals_the_packages_frame_reader(path):
    """The frames are decoded a block at a time; the c3d package's own read_frames is the reference."""
    import c3d

    rec = recordings.load_c3d(path)
    with open(path, "rb") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frames = list(c3d.Reader(f).read_frames(copy=True))
    pts = np.stack([p for _, p, _ in frames])
    ref = pts[:, :, :3].astype(float) * c3d_reader.UNITS_M[rec.point_units_file.lower()]
    ref[pts[:, :, 3] < 0] = np.nan
    n = rec.points.shape[0]
    assert len(frames) == n
    assert np.array_equal(np.isnan(rec.points), np.isnan(ref))
    assert np.allclose(rec.points, ref, rtol=1e-6, atol=1e-9, equal_nan=True)
    analog = np.concatenate([a for _, _, a in frames], axis=1)
    assert np.allclose(rec.analog, analog, rtol=1e-6, atol=1e-9)


def test_more_than_255_labels_continue_in_labels2(tmp_path):
    import c3d

    w = c3d.Writer(point_rate=100.0, analog_rate=0.0)
    w.set_point_labels(["A", "B"])
    packed, size = c3d.Writer.pack_labels(["C"])
    w.point_group.add_str("LABELS2", "labels 256 and on", packed, size, 1)
    w.add_frames([(np.ones((3, 5), np.float32), np.zeros((0, 0)))] * 5)
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        w.write(buf)
    rec = recordings.load_c3d(save(tmp_path, buf.getvalue()))
    assert rec.point_labels == ["A", "B", "C"] and rec.points.shape == (5, 3, 3)


def test_analog_only_file(tmp_path):
    # One float marker (16 bytes) + 2 channels x 2 samples (16 bytes) a frame; saying 0 markers
    # makes the frames analog-only (16 bytes): the counts say 20 frames, read 20 of them.
    raw = write_c3d(n_frames=20, n_points=1)
    patch(raw, "POINT:USED", "<H", 0)
    header(raw, "point_count", 0)
    rec = recordings.load_c3d(save(tmp_path, raw))
    assert rec.points.shape == (20, 0, 3) and rec.analog.shape == (2, 40)
    assert emg_channels.default_choice(rec).labels == ["Biceps", "Triceps"]


def test_marker_label_prefixes():
    from synergist.analysis import marker_labels as ml

    assert ml.bare_labels(["Daphnee:STER", "boite:avant_gauche"]) == ["STER", "avant_gauche"]
    assert ml.bare_labels(["Skeleton 001:C7", "Skeleton 001:CLAV"]) == ["C7", "CLAV"]
    assert ml.bare_labels(["Skeleton_002_C7", "Unlabeled 1234"]) == ["C7", "Unlabeled 1234"]
    assert ml.bare_labels(["R_SHO", "R_ELB"]) == ["R_SHO", "R_ELB"]  # a 2-character prefix is kept
    assert ml.find(["A:C7", "B:C7"], "C7") is None  # ambiguous without the prefix
    assert ml.find(["A:C7", "B:C7"], "b:c7") == 1  # exact, case-insensitive


def test_more_than_65535_frames(tmp_path):
    """The header's and POINT:FRAMES' 16 bits saturate; TRIAL:ACTUAL_END_FIELD holds the count."""
    raw = write_c3d(n_frames=1, n_points=1, analog=())
    start = (struct.unpack("<H", raw[16:18])[0] - 1) * 512
    n = 70_000
    frames = np.zeros((n, 4), np.float32)
    frames[:, 0] = np.arange(n)
    raw = raw[:start] + frames.tobytes()
    patch(raw, "POINT:FRAMES", "<H", 0xFFFF)
    span(raw, n)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = recordings.load_c3d(save(tmp_path, raw))
    assert rec.points.shape == (n, 1, 3) and rec.points[-1, 0, 0] == pytest.approx((n - 1) * 1e-3)
