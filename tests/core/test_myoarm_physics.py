"""Issue 22's model edits on MyoArm (bpy-free): joint ranges that hold a pitch, vmax from the source
(MoBL-ARMS: 10 l_o/s for every muscle), bounded per-group athlete strength, fitted from a real pitch's
torque demand (reads ../shared/data, never copied)."""

import warnings
from pathlib import Path

import numpy as np
import pytest

from synergist.errors import SynergistError
from synergist.sim.myoarm import simulate as MSim
from synergist.sim.myoarm import spec as Sp
from synergist.sim.myoarm.prune import pruned
from synergist.sim.myoarm import strength as ST
from synergist.workflows import motion_synergies as MS

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real-throws"
PITCH = DATA / "000870_003252_74_195_002_FF_808.c3d"


def _build(**kw):
    return Sp.build(Sp.Options(hand_muscles="none", girdle="locked", timestep_s=0.005, **kw), cache=False)[0]


def test_published_ranges_are_the_published_models():
    model = _build(ranges="published")
    got = np.degrees(MSim.info(model).range)
    for j, d in enumerate(Sp.DOFS):
        assert got[j] == pytest.approx(Sp.PUBLISHED_RANGES_DEG[d], abs=0.1), d


def test_pitch_ranges_widen_only_the_listed_joints_to_hold_the_recorded_layback():
    pub, pitch = (np.degrees(MSim.info(_build(ranges=r)).range) for r in ("published", "pitch"))
    for j, d in enumerate(Sp.DOFS):
        if d in Sp.PITCH_RANGES_DEG:
            lo, hi = Sp.PITCH_RANGES_DEG[d]
            assert pitch[j][0] == pytest.approx(min(lo, pub[j][0]), abs=0.1)
            assert pitch[j][1] == pytest.approx(max(hi, pub[j][1]), abs=0.1)
        else:
            assert pitch[j] == pytest.approx(pub[j], abs=1e-6), d
    # the recorded layback of the shared pitches (external rotation to about -133 deg of shoulder_rot) fits
    assert pitch[Sp.DOFS.index("shoulder_rot")][0] <= -180.0 and pitch[Sp.DOFS.index("elbow_flexion")][1] >= 150.0


def test_vmax_comes_from_the_source_for_every_muscle():
    src, shipped = _build(vmax="source"), _build(vmax="myo-sim")
    ms, mm = MSim.info(src).muscles, MSim.info(shipped).muscles
    assert np.all(src.actuator_gainprm[ms, 6] == Sp.VMAX_L0_S) and np.all(src.actuator_biasprm[ms, 6] == Sp.VMAX_L0_S)
    assert np.sum(shipped.actuator_gainprm[mm, 6] < 2.0) >= 6  # myo-sim ships 1.5 on the forearm and wrist muscles


def test_strength_factors_scale_their_group_only_and_are_bounded():
    pub, strong = _build(), _build(strength=(("elbow", 2.0),))
    inf = MSim.info(pub)
    for i, a in enumerate(inf.muscles):
        name = inf.muscle_names[i]
        f = 2.0 if Sp.muscle_group(name) == "elbow" else 1.0
        assert strong.actuator_gainprm[a, 2] == pytest.approx(f * pub.actuator_gainprm[a, 2]), name
        assert strong.actuator_biasprm[a, 2] == pytest.approx(f * pub.actuator_biasprm[a, 2]), name
    assert all(Sp.muscle_group(n) for n in inf.muscle_names)  # every muscle of the build has a group
    for bad in ((("elbow", 3.5),), (("elbow", 0.5),), (("legs", 2.0),)):
        with pytest.raises(SynergistError, match="strength"):
            Sp.Options(strength=bad).check()


def test_a_strength_build_is_the_published_build_rescaled_without_compiling_again():
    """``spec.build`` with strength factors copies the (cached) published-F0 build and scales its F0
    (no second 1.5-2 s compile in ``motion-synergies``): every model array equals a build from scratch."""
    opts = Sp.Options(hand_muscles="none", girdle="locked", timestep_s=0.005, ranges="pitch", vmax="source",
                      strength=(("shoulder", 3.0), ("elbow", 2.5)))
    got, removed = Sp.build(opts, cache=False)
    spec = Sp.published_spec()
    scratch_removed = Sp.edit(spec, opts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scratch, scratch_removed["unused"] = pruned(spec, spec.compile(), opts.contacts)
        scratch = Sp._place_base(scratch)
    Sp._set_muscles(scratch, opts)
    assert removed == scratch_removed
    arrays = [n for n in dir(scratch) if not n.startswith("_") and isinstance(getattr(scratch, n), np.ndarray)]
    assert len(arrays) > 100 and "actuator_gainprm" in arrays
    for name in arrays:
        assert np.array_equal(getattr(got, name), getattr(scratch, name), equal_nan=True), name
    plain = Sp.build(Sp.Options(hand_muscles="none", girdle="locked", timestep_s=0.005, ranges="pitch",
                                vmax="source"))[0]
    assert got is not plain and not np.array_equal(got.actuator_gainprm, plain.actuator_gainprm)


def test_strength_fit_on_a_real_pitch_is_bounded_and_says_what_it_could_not_carry():
    arm = MS.myoarm_model(())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q, base, _ = arm.motion(PITCH, 200.0, None)
    inv = arm.inverse(q, 200.0, base=base)
    fit = ST.fit(arm.model, inv)
    assert set(fit["factors"]) == set(ST.GROUP_DOFS)
    for g, f in fit["factors"].items():
        assert 1.0 <= f <= Sp.MAX_STRENGTH_FACTOR
        assert f == pytest.approx(min(max(fit["needed"][g], 1.0), Sp.MAX_STRENGTH_FACTOR), abs=1e-3)
        assert fit["published_F0_N"][g] > 0
    over = [g for g, v in fit["needed"].items() if v > Sp.MAX_STRENGTH_FACTOR]
    assert len(fit["notes"]) == len(over) and all(any(g in n for n in fit["notes"]) for g in over)
    # a group none of whose DoF is muscle-driven keeps its published strength
    only = ST.fit(arm.model, inv, dofs=["elbow_flexion"])
    assert set(only["factors"]) == {"elbow"}
