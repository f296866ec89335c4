"""MyoArm builds kept on disk between sessions (``sim/myoarm/build_cache.py``): a build loaded from
its file is the compiled one bit for bit (every array, the options, a rollout) without compiling;
an unreadable file is replaced, other code or options compile afresh, the folder holds at most
``KEEP`` builds and can be turned off (bpy-free)."""

import numpy as np
import pytest

from synergist.sim.myoarm import build_cache as BC
from synergist.sim.myoarm import simulate as MSim
from synergist.sim.myoarm import spec as Sp

OPTS = Sp.Options(girdle="locked", hand_muscles="none", timestep_s=0.005)


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A fresh build folder and an empty in-memory cache (restored after the test)."""
    monkeypatch.setattr(Sp, "_CACHE", {})
    BC.set_folder(tmp_path)
    yield tmp_path
    BC.set_folder(None)


def _arrays(m):
    return {a: getattr(m, a) for a in dir(m) if not a.startswith("_") and isinstance(getattr(m, a), np.ndarray)}


def test_a_build_from_disk_is_the_compiled_one_without_compiling(folder, monkeypatch):
    model, removed = Sp.build(OPTS)
    files = sorted(p.suffix for p in folder.iterdir())
    assert files == [".json", ".mjb"]
    fresh, removed_fresh = Sp.build(OPTS, cache=False)
    Sp._CACHE.clear()  # a new session: only the disk has it

    def no_compile():
        raise AssertionError("compiled although the build was on disk")

    monkeypatch.setattr(Sp, "published_spec", no_compile)
    loaded, removed_loaded = Sp.build(OPTS)
    assert loaded is not model and removed_loaded == removed == removed_fresh
    a, b = _arrays(fresh), _arrays(loaded)
    assert a.keys() == b.keys() and len(a) > 300
    for k in a:
        assert a[k].shape == b[k].shape and np.array_equal(a[k], b[k], equal_nan=True), k
    assert str(fresh.opt) == str(loaded.opt) and fresh.names == loaded.names
    u = np.random.default_rng(1).uniform(0.0, 0.6, (60, len(MSim.info(fresh).muscle_names)))
    qa, qb = MSim.simulate(fresh, u, 100.0).q, MSim.simulate(loaded, u, 100.0).q
    assert np.ptp(qa, axis=0).max() > 0.05 and np.array_equal(qa, qb)
    assert Sp.build(OPTS)[0] is loaded  # then from memory
    # a build with strength factors is the plain build's copy, rescaled: nothing new on disk
    strong, _ = Sp.build(Sp.Options(**{**OPTS.__dict__, "strength": (("elbow", 2.0),)}))
    assert strong.actuator_gainprm[:, 2].max() > loaded.actuator_gainprm[:, 2].max()
    assert len(list(folder.glob("*.mjb"))) == 1


def test_an_unreadable_build_file_compiles_and_is_replaced(folder):
    Sp.build(OPTS)
    (mjb,) = folder.glob("*.mjb")
    mjb.write_bytes(b"not a model")
    Sp._CACHE.clear()
    model, _ = Sp.build(OPTS)
    assert model.nu > 20 and mjb.stat().st_size > 1_000_000  # compiled again and written whole
    assert not list(folder.glob("*.part"))


def test_other_code_options_or_versions_name_other_files(folder, monkeypatch):
    key = (("girdle", "locked"),)
    n0 = BC.name(key)
    assert BC.name(key) == n0 and BC.name((("girdle", "coupled"),)) != n0
    monkeypatch.setattr(BC, "_CODE", ["an edited build"])
    assert BC.name(key) != n0
    monkeypatch.setattr(BC, "_CODE", [])
    monkeypatch.setattr(BC.mujoco, "__version__", "0.0.1")
    assert BC.name(key) != n0


def test_the_folder_keeps_the_most_recent_builds_and_can_be_off(folder, monkeypatch):
    import mujoco

    tiny = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><joint/><geom size='.1'/></body></worldbody></mujoco>")
    monkeypatch.setattr(BC, "KEEP", 2)
    for i in range(4):
        BC.save((("n", i),), tiny, {"i": i})
    assert len(list(folder.glob("*.mjb"))) == 2 and len(list(folder.glob("*.json"))) == 2
    assert BC.load((("n", 0),)) is None  # the oldest went
    m, rem = BC.load((("n", 3),))
    assert rem == {"i": 3} and m.nq == 1
    monkeypatch.setenv("SYNERGIST_CACHE_DIR", "off")
    assert BC.folder() is None and BC.load((("n", 3),)) is None  # off also over a chosen folder (Blender's)
    BC.set_folder(None)
    assert BC.folder() is None
    BC.save((("n", 9),), tiny, {})  # nothing written anywhere
    monkeypatch.setenv("SYNERGIST_CACHE_DIR", str(folder / "elsewhere"))
    assert BC.folder() == folder / "elsewhere" / "myoarm"
    BC.save((("n", 9),), tiny, {})
    assert BC.load((("n", 9),))[1] == {}
