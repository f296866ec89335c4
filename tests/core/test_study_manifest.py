"""Study manifests (CSV, TOML): the file route and one-line errors naming the line."""

import numpy as np
import pytest

from synergist.demo import study as demo_study
from synergist.analysis import study
from synergist.errors import SynergistError


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    st, _ = demo_study.make_study(n_subjects=3, trials_per_condition=2, seed=5)
    out = tmp_path_factory.mktemp("study")
    return st, demo_study.write_files(out / "toml", st), demo_study.write_files(out / "csv", st, fmt="csv")


def test_toml_and_csv_give_the_same_study(files):
    st, toml_path, csv_path = files
    a, b = study.read_manifest(toml_path), study.read_manifest(csv_path)
    for s in (a, b):
        assert s.muscles == st.muscles and s.conditions == st.conditions
        assert [x.name for x in s.subjects] == [x.name for x in st.subjects]
        assert [len(x.trials) for x in s.subjects] == [6, 6, 6]
    assert a.subjects[1].height_m == pytest.approx(st.subjects[1].height_m, abs=1e-4)
    assert b.subjects[2].mass_kg == pytest.approx(st.subjects[2].mass_kg, abs=0.01)


def test_file_route_loads_envelopes_and_markers(files):
    st, toml_path, _ = files
    s = study.read_manifest(toml_path)
    sub, trial = s.subjects[0], s.subjects[0].trials[0]
    study.load_trial(trial, sub, s)
    ref = st.subjects[0].trials[0]
    assert trial.A.shape == np.asarray(ref.A).shape and trial.rate_hz == ref.rate_hz
    # the EMG chain recovers the planted envelopes' shapes from the raw 1 kHz EMG
    rho = [np.corrcoef(trial.A[i], ref.A[i])[0, 1] for i in range(len(s.muscles))]
    assert min(rho) > 0.7
    assert trial.hand_m == pytest.approx(ref.hand_m, abs=1e-6)  # mm in the file -> m
    res = study.analyse(s, n=2, restarts=2, progress=None)
    assert res["clustering"]["best_k"] == 2
    v = [res["release_speed_by_condition"][c] for c in res["conditions"]]
    assert np.all(np.diff(v) > 0)
    # the files keep the planted rise of coefficient energy with distance (one scale per subject)
    energy = np.array([res["energy_by_condition"][c] for c in res["conditions"]])  # conditions x N
    assert np.all(np.diff(energy, axis=0) > 0), res["energy_by_condition"]


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    for f in ("a", "b", "c", "d", "e", "t0", "t1", "t2", "t3", "t4", "t5"):
        (tmp_path / f"{f}.c3d").write_bytes(b"x")
    return p


CSV_HEAD = "file,subject,condition,height_m\n"


def _csv_rows(n=2, conds=("2m", "7m")):
    return "".join(f"t{k * n + i}.c3d,S01,{c},1.8\n" for k, c in enumerate(conds) for i in range(n))


def _one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_csv_missing_file_names_the_line(tmp_path):
    p = _write(tmp_path, "m.csv", "# comment\n" + CSV_HEAD + _csv_rows() + "zz.c3d,S01,7m,1.8\n")
    with pytest.raises(SynergistError) as exc:
        study.read_manifest(p)
    msg = _one_line(exc)
    assert "line 7" in msg and "'zz.c3d'" in msg and "does not exist" in msg


def test_csv_unknown_field_and_bad_height(tmp_path):
    p = _write(tmp_path, "m.csv", "file,subject,condition,height_m,heigth\n")
    with pytest.raises(SynergistError, match=r"line 1: unknown field 'heigth'"):
        study.read_manifest(p)
    p = _write(tmp_path, "n.csv", CSV_HEAD + "a.c3d,S01,2m,tall\n")
    with pytest.raises(SynergistError, match=r"line 2: height_m 'tall' is not a number"):
        study.read_manifest(p)
    p = _write(tmp_path, "o.csv", CSV_HEAD + "a.c3d,S01,2m,1.8\nb.c3d,S01,2m,1.9\n")
    with pytest.raises(SynergistError, match=r"line 3: subject S01 height 1.9 m differs from 1.8 m on line 2"):
        study.read_manifest(p)


def test_csv_condition_with_one_trial_names_its_line(tmp_path):
    p = _write(tmp_path, "m.csv", CSV_HEAD + _csv_rows() + "a.c3d,S01,4m,1.8\n")
    with pytest.raises(SynergistError) as exc:
        study.read_manifest(p)
    msg = _one_line(exc)
    assert "line 6" in msg and "1 trial(s) in condition '4m'" in msg and "S01" in msg


TOML = """[study]
muscles = ["DeltA", "Bic"]

[[subject]]
name = "S01"
height_m = 1.8
{extra}
[[trial]]
file = "a.c3d"
subject = "S01"
condition = "2m"

[[trial]]
file = "b.c3d"
subject = "S01"
condition = "2m"

[[trial]]
file = "{file}"
subject = "{subject}"
condition = "7m"

[[trial]]
file = "d.c3d"
subject = "S01"
condition = "7m"
"""


def test_toml_errors_name_the_line(tmp_path):
    ok = _write(tmp_path, "ok.toml", TOML.format(extra="", file="c.c3d", subject="S01"))
    assert len(study.read_manifest(ok).subjects[0].trials) == 4
    cases = [
        (dict(extra="heigth_m = 1.9", file="c.c3d", subject="S01"), "line 7: unknown subject field 'heigth_m'"),
        (dict(extra="", file="missing.c3d", subject="S01"), "line 19: file 'missing.c3d' does not exist"),
        (dict(extra="", file="c.c3d", subject="S09"), "line 18: trial of unknown subject 'S09'"),
    ]
    for i, (kw, expected) in enumerate(cases):
        p = _write(tmp_path, f"bad{i}.toml", TOML.format(**kw))
        with pytest.raises(SynergistError) as exc:
            study.read_manifest(p)
        assert expected in _one_line(exc)
    one = TOML.format(extra="", file="c.c3d", subject="S01").rsplit("[[trial]]", 1)[0]
    p = _write(tmp_path, "one.toml", one)
    with pytest.raises(SynergistError) as exc:
        study.read_manifest(p)
    assert "line 18: subject S01 has 1 trial(s) in condition '7m'" in _one_line(exc)


def test_in_memory_study_validation():
    s = study.Study(muscles=["DeltA", "Bic"])
    s.add_subject("S01", 1.8)
    with pytest.raises(SynergistError, match="unknown subject 'S02'"):
        s.add_trial("S02", study.Trial(name="t", condition="2m"))
    for k, c in enumerate(("2m", "2m", "7m")):
        s.add_trial("S01", study.Trial(name=f"t{k}", condition=c))
    with pytest.raises(SynergistError, match="1 trial\\(s\\) in condition '7m'"):
        s.validate()
    with pytest.raises(SynergistError, match="height_m must be positive"):
        s.add_subject("S02", -1.0)


def test_study_verb_on_a_manifest(files, tmp_path, capsys):
    from synergist import cli

    _, toml_path, _ = files
    assert cli.main(["study", str(toml_path), "--out", str(tmp_path / "o"), "--n", "2", "--restarts", "2",
                     "--no-plots"]) == 0
    assert "best k = 2" in capsys.readouterr().out
    assert (tmp_path / "o" / "study.json").is_file()
    bad = tmp_path / "bad.csv"
    bad.write_text("file,subject,condition,height_m\nnope.c3d,S01,2m,1.8\n")
    assert cli.main(["study", str(bad), "--out", str(tmp_path / "p")]) == 1
    err = capsys.readouterr().err
    assert "line 2: file 'nope.c3d' does not exist" in err and err.count("\n") == 1


def test_csv_channel_mapping_picks_channels_by_label(files, tmp_path):
    st, _, csv_path = files
    lines = csv_path.read_text().splitlines()
    head = [ln for ln in lines if ln and not ln.startswith("#")]
    mapping = "Bic=Bic;DeltA=DeltA;WrstE=WrstE"
    rows = [head[0] + ",channels"] + [f"{csv_path.parent}/{ln.split(',', 1)[0]},{ln.split(',', 1)[1]},{mapping}"
                                       for ln in head[1:]]
    p = tmp_path / "mapped.csv"
    p.write_text("\n".join(rows) + "\n")
    s = study.read_manifest(p)
    assert s.muscles == ["Bic", "DeltA", "WrstE"]
    sub = s.subjects[0]
    study.load_trial(sub.trials[0], sub, s)
    ref = np.asarray(st.subjects[0].trials[0].A)
    for row, src in enumerate([2, 0, 5]):
        assert np.corrcoef(sub.trials[0].A[row], ref[src])[0, 1] > 0.7


# --- issue 11: duplicates, numbers, types, encodings ---------------------------------------
def _raises_at(path, line, *words):
    with pytest.raises(SynergistError) as exc:
        study.read_manifest(path)
    msg = _one_line(exc)
    assert f"{path} line {line}:" in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


def test_duplicate_trials_are_refused(tmp_path):
    p = _write(tmp_path, "dup.csv", CSV_HEAD + _csv_rows() + "t1.c3d,S01,7m,1.8\n")
    _raises_at(p, 6, "'t1.c3d' is already listed on line 3")
    p = _write(tmp_path, "dup2.csv", "file,subject,condition,height_m,name\n"
               "a.c3d,S01,2m,1.8,x\nb.c3d,S01,2m,1.8,x\nc.c3d,S01,7m,1.8,\nd.c3d,S01,7m,1.8,\n")
    _raises_at(p, 3, "second trial named 'x'", "line 2")
    p = _write(tmp_path, "dup.toml", TOML.format(extra="", file="a.c3d", subject="S01"))
    _raises_at(p, 18, "'a.c3d' is already listed on line 8")


@pytest.mark.parametrize("mass, words", [("nan", "mass_kg nan is not a finite number"),
                                         ("-70", "mass_kg -70.0 is outside 20..250 kg"),
                                         ("inf", "mass_kg inf is not a finite number"), ("heavy", "is not a number"),
                                         ("1" * 100, "a number of 100 characters")])
def test_csv_mass_is_finite_and_positive(tmp_path, mass, words):
    p = _write(tmp_path, "m.csv", "file,subject,condition,height_m,mass_kg\n"
               f"a.c3d,S01,2m,1.8,72\nb.c3d,S01,2m,1.8,{mass}\n")
    _raises_at(p, 3, words)


@pytest.mark.parametrize("extra, line, words", [
    ("mass_kg = -3.0", 7, ["mass_kg -3.0 is outside 20..250 kg"]),
    ("mass_kg = nan", 7, ["mass_kg nan is not a finite number"]),
    ("mass_kg = true", 7, ["mass_kg True is not a number"]),
    ("mass_kg = \"72\"", 7, ["mass_kg '72' is not a number"]),  # a string is not coerced
    ("mass_kg = 1e308", 7, ["is outside 20..250 kg"]),
    ("height_m = 0", 6, ["height_m 0 is outside 0.5..2.5 m"]),
    ("height_m = 1e-300", 6, ["height_m 1e-300 is outside 0.5..2.5 m"]),
    ("height_m = \"1.7\"", 6, ["height_m '1.7' is not a number"]),
])
def test_toml_subject_numbers(tmp_path, extra, line, words):
    text = TOML.format(extra=extra, file="c.c3d", subject="S01")
    if extra.startswith("height_m"):
        text = text.replace("height_m = 1.8\n", "", 1)
    p = _write(tmp_path, "n.toml", text)
    _raises_at(p, line, *words)


@pytest.mark.parametrize("head, line, words", [
    ('lowpass_hz = 0', 3, ["lowpass_hz 0 is outside 0.1..1000 Hz"]),
    ('lowpass_hz = -6', 3, ["lowpass_hz -6 is outside"]),
    ('lowpass_hz = inf', 3, ["lowpass_hz inf is not a finite number"]),
    ('lowpass_hz = "six"', 3, ["lowpass_hz 'six' is not a number"]),
    ('conditions = "2m"', 3, ["conditions '2m' is not a list of non-empty strings"]),
    ('hand_marker = 5', 3, ["hand_marker 5 is not a non-empty string"]),
    ('subsets = { S = ["DeltA", 3] }', 3, ["subset S"]),
    ('channels = { DeltA = 1 }', 3, ["channels"]),
])
def test_toml_study_fields_are_typed(tmp_path, head, line, words):
    text = TOML.format(extra="", file="c.c3d", subject="S01").replace('muscles = ["DeltA", "Bic"]\n',
                                                                    f'muscles = ["DeltA", "Bic"]\n{head}\n')
    _raises_at(_write(tmp_path, "t.toml", text), line, *words)


def test_toml_wrong_types_name_their_line(tmp_path):
    base = TOML.format(extra="", file="c.c3d", subject="S01")
    cases = [
        (base.replace('muscles = ["DeltA", "Bic"]', 'muscles = "DeltA"'), 2, "muscles 'DeltA' is not a list"),
        (base.replace('name = "S01"', "name = 1"), 5, "subject name 1 is not a non-empty string"),
        (base.replace('condition = "7m"', "condition = 7", 1), 21, "condition 7 is not a non-empty string"),
        (base.replace('file = "c.c3d"', "file = 3"), 19, "file 3 is not a non-empty string"),
        ('subject = 3\n[study]\nmuscles = ["A", "B"]\n', 1, "subject must be tables [[subject]]"),
        (base.replace("height_m = 1.8", "height_m = 1.8.0"), 6, "not valid TOML"),
    ]
    for i, (text, line, words) in enumerate(cases):
        _raises_at(_write(tmp_path, f"w{i}.toml", text), line, words)


def test_encodings_bom_accepted_and_non_utf8_refused(tmp_path):
    text = "file,subject,condition,height_m,channels\n" + "".join(
        f"t{i}.c3d,S01,{c},1.8,DeltA=DeltA;Bic=Bic\n" for i, c in enumerate(("2m", "2m", "7m", "7m")))
    p = tmp_path / "bom.csv"
    _write(tmp_path, "bom.csv", "")
    p.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert len(study.read_manifest(p).subjects[0].trials) == 4
    t = tmp_path / "bom.toml"
    _write(tmp_path, "bom.toml", "")
    t.write_bytes(b"\xef\xbb\xbf" + TOML.format(extra="", file="c.c3d", subject="S01").encode())
    assert study.read_manifest(t).muscles == ["DeltA", "Bic"]
    latin = tmp_path / "latin.csv"
    latin.write_bytes((CSV_HEAD + _csv_rows()).encode() + "# Jos\u00e9's trials\n".encode("latin-1"))
    _raises_at(latin, 6, "byte 0xe9 is not UTF-8")
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'[study]\nname = "caf\xe9"\n')
    _raises_at(bad, 2, "not UTF-8")


def test_csv_empty_fields_and_empty_file(tmp_path):
    _raises_at(_write(tmp_path, "e.csv", CSV_HEAD + "a.c3d,,2m,1.8\n"), 2, "empty subject")
    _raises_at(_write(tmp_path, "f.csv", CSV_HEAD + "a.c3d,S01,,1.8\n"), 2, "empty condition")
    _raises_at(_write(tmp_path, "g.csv", "# nothing\n"), 1, "empty manifest")
    _raises_at(_write(tmp_path, "h.csv", "file,subject,condition,height_m,file\n"), 1, "twice")


def test_in_memory_duplicates_are_refused_too():
    s = study.Study(muscles=["DeltA", "Bic"])
    s.add_subject("S01", 1.8)
    for name, c in (("a", "2m"), ("b", "2m"), ("c", "7m"), ("a", "7m")):
        s.add_trial("S01", study.Trial(name=name, condition=c))
    with pytest.raises(SynergistError, match="second trial named 'a'"):
        s.validate()
    with pytest.raises(SynergistError, match="mass_kg must be positive"):
        s.add_subject("S02", 1.7, mass_kg=float("nan"))
