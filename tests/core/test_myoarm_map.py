"""EMG channels -> MyoArm muscles (sim/myoarm/muscle_map.py), with the shared file's labels."""

import json
from pathlib import Path

import numpy as np
import pytest

from synergist.analysis import channels as Ch
from synergist.analysis import recordings
from synergist.errors import SynergistError
from synergist.sim.myoarm import muscle_map as MM
from synergist.sim.myoarm import spec as Sp

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real" / "markers_analogs.c3d"
MUSCLES = ("DELT1", "DELT2", "DELT3", "SUPSP", "INFSP", "SUBSC", "TMIN", "TMAJ", "PECM1", "PECM2", "PECM3",
           "LAT1", "LAT2", "LAT3", "CORB", "TRIlong", "TRIlat", "TRImed", "ANC", "SUP", "BIClong", "BICshort",
           "BRA", "BRD", "ECRL", "ECRB", "ECU", "FCR", "FCU", "PL", "PT", "PQ")


@pytest.fixture(scope="module")
def emg_labels():
    rec = recordings.load(str(DATA))
    return [lab for lab in rec.analog_labels if "EMG" in lab and not lab.startswith("Sensor")]


def test_shared_file_channels_map(emg_labels):
    assert len(emg_labels) == 13
    mm = MM.build(emg_labels, MUSCLES)
    src = {m: s for m, s in mm.source.items()}
    assert src["DELT1"] == ("channel", "Delt_ant.EMG1") and src["DELT3"] == ("channel", "Delt_post.EMG3")
    assert src["BIClong"] == src["BICshort"] == ("channel", "Biceps.EMG4")
    assert {src[m][1] for m in ("TRIlong", "TRIlat", "TRImed")} == {"Triceps.EMG5"}
    assert all(src[m] == ("channel", "Pec.IM EMG12") for m in ("PECM1", "PECM2", "PECM3"))
    assert all(src[m] == ("channel", "Gd_dors.IM EMG13") for m in ("LAT1", "LAT2", "LAT3"))
    assert src["SUPSP"][1] == "Supra.EMG9" and src["INFSP"][1] == "Infra.EMG10" and src["SUBSC"][1] == "Subscap.EMG11"
    rep = mm.report()
    assert {r["channel"] for r in rep["not_mapped"]} == {"Trap_sup.EMG6", "Trap_inf.EMG7", "Gd_dent.EMG8"}
    assert all("scapula" in r["reason"] for r in rep["not_mapped"])
    assert {r["muscle"] for r in rep["muscles"]} == set(MUSCLES)
    # the thesis's names (what the extraction calls these channels) map the same way
    thesis = [Ch.name_for(lab) for lab in emg_labels]
    mt = MM.build(thesis, MUSCLES)
    assert all(mt.source[m][0] == mm.source[m][0] for m in MUSCLES)
    assert {mt.source[m][1] for m in ("TRIlong", "TRIlat", "TRImed")} == {"TrpLg"}


def test_unmapped_treatments_and_excitations():
    chans = ["DeltA", "Bic", "TrpLg", "TrpLt"]
    nb = MM.build(chans, MUSCLES)  # default: neighbours
    assert nb.source["TRIlat"] == ("channel", "TrpLt")  # the specific channel beats TrpLg's three heads
    assert nb.source["BRA"] == ("neighbour", "BIClong", "Bic")
    assert nb.source["DELT2"] == ("neighbour", "DELT1", "DeltA")
    assert nb.source["ECU"] == ("baseline", MM.BASELINE)  # no driven neighbour in its chain
    bl = MM.build(chans, MUSCLES, {"unmapped": "baseline", "baseline": 0.05,
                                   "muscles": {"BRA": {"treatment": "neighbour"}}})
    assert bl.source["DELT2"] == ("baseline", 0.05) and bl.source["BRA"][0] == "neighbour"
    W = np.array([[0.8, 0.0], [0.1, 0.9], [0.5, 0.2], [0.3, 0.3]])
    C = np.array([[0.5, 1.0, 0.0], [0.2, 0.4, 1.2]])
    a = bl.excitations(W, C)
    i = {m: k for k, m in enumerate(MUSCLES)}
    np.testing.assert_allclose(a[:, i["DELT1"]], W[0] @ C)
    np.testing.assert_allclose(a[:, i["BRA"]], np.clip(W[1] @ C, 0, 1))  # clipped at 1
    np.testing.assert_allclose(a[:, i["DELT2"]], 0.05)
    assert bl.report()["driven"] == 7  # DELT1, BIClong, BICshort, TRIlong, TRImed, TRIlat, BRA


def test_map_files_json_and_toml(tmp_path):
    j = tmp_path / "map.json"
    j.write_text(json.dumps({"channels": {"MyBrd": ["BRD"]}, "unmapped": "baseline", "baseline": 0.0}))
    mm = MM.build(["MyBrd", "DeltA"], MUSCLES, j)
    assert mm.source["BRD"] == ("channel", "MyBrd") and mm.source["TMIN"] == ("baseline", 0.0)
    t = tmp_path / "map.toml"
    t.write_text('unmapped = "neighbour"\n[neighbours]\nTMIN = "DELT1"\n')
    assert MM.build(["DeltA"], MUSCLES, t).source["TMIN"] == ("neighbour", "DELT1", "DeltA")
    bad = tmp_path / "bad.json"
    bad.write_text('{"channels": {"X": ["NOPE"]}}')
    with pytest.raises(SynergistError, match="NOPE"):
        MM.build(["X"], MUSCLES, bad)
    bad.write_text('{"unmaped": "baseline"}')
    with pytest.raises(SynergistError, match="unknown muscle-map key 'unmaped'"):
        MM.build(["DeltA"], MUSCLES, bad)
    bad.write_text("{")
    with pytest.raises(SynergistError, match="not a valid JSON"):
        MM.build(["DeltA"], MUSCLES, bad)
    with pytest.raises(SynergistError, match="unmapped = .zero."):
        MM.build(["DeltA"], MUSCLES, {"unmapped": "zero"})
    with pytest.raises(SynergistError, match="rows"):
        MM.build(["DeltA"], MUSCLES).weights(np.ones((3, 2)))


def test_dictionary_names_real_muscles():
    known = set(MUSCLES) | {m for m in MM.NEIGHBOURS} | {"FDS2", "FDS3", "FDS4", "FDS5", "FDP2", "FDP3", "FDP4",
                                                         "FDP5", "EDC2", "EDC3", "EDC4", "EDC5"}
    for key, ms in MM.DICTIONARY.items():
        assert set(ms) <= known, key
    assert set(MM.NEIGHBOURS.values()) <= known
    assert Sp.DOFS[1] == "shoulder_elv"


def test_rows_named_after_model_muscles_drive_those_muscles():
    """MyoArm's own synergies (motion-synergies --model myoarm) name their rows DELT1, BIClong, ...:
    each drives its muscle alone (before, none matched the dictionary and nothing was driven)."""
    mm = MM.build(["DELT1", "BIClong", "TRIlat", "Bic"], MUSCLES)
    assert mm.source["DELT1"] == ("channel", "DELT1") and mm.source["TRIlat"] == ("channel", "TRIlat")
    assert mm.source["BIClong"] == ("channel", "BIClong")  # the exact row beats the generic biceps channel
    assert mm.source["BICshort"] == ("channel", "Bic") and not mm.not_mapped
    W = np.array([[1.0], [0.5], [0.0], [0.2]])
    a = mm.excitations(W, np.ones((1, 3)))
    assert a[0, MUSCLES.index("DELT1")] == pytest.approx(1.0) and a[0, MUSCLES.index("BIClong")] == pytest.approx(0.5)


@pytest.mark.parametrize("content, words", [
    ('{"channels": ["Delt_ant"]}', "channels ['Delt_ant'] is not a table"),
    ('{"channels": {"Delt_ant": 5}}', "channels.Delt_ant = 5 must be a muscle name"),
    ('{"neighbours": {"TMIN": ["INFSP"]}}', "neighbours.TMIN ['INFSP'] is not a non-empty string"),
    ('{"neighbours": []}', "neighbours [] is not a table"),
    ('{"muscles": {"BRA": 3}}', "muscles.BRA 3 is not a table"),
    ('{"muscles": {"BRA": {"treatment": ["x"]}}}', "muscles.BRA.treatment = ['x'] must be"),
    ('{"muscles": {"BRA": {"value": "0.1"}}}', "muscles.BRA.value '0.1' is not a number"),
    ('{"baseline": true}', "baseline True is not a number"),
    ('{"baseline": 1e308}', "baseline 1e+308 is outside 0..1"),
    ('{"unmapped": ["baseline"]}', "unmapped = ['baseline'] must be"),
    ("[" * 100_000 + "]" * 100_000, "nested deeper than 16 levels"),
    ('{"baseline": ' + "1" * 100_000 + "}", "a number of 100000 characters"),
    (b'{"channels": {"caf\xe9": "BRA"}}', "byte 0xe9 is not UTF-8"),
    (b"\xff\xfe{\x00}\x00", "byte 0xff is not UTF-8"),
])
def test_map_file_types_are_checked_not_coerced(tmp_path, content, words):
    """Wrong types, deep nesting, huge numbers and non-UTF-8 in a muscle map file: one line
    naming the file and the key (analysis.bounded_input), never a TypeError or RecursionError."""
    p = tmp_path / "map.json"
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(SynergistError) as exc:
        MM.build(["Delt_ant"], MUSCLES, p)
    msg = str(exc.value)
    assert str(p) in msg and words in msg and "\n" not in msg and len(msg) < 300, msg
