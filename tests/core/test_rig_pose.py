"""sim/rig_pose.py: ISB angles / MoBL coordinates -> bone-local rotations of a rig (bpy-free)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from synergist.errors import SynergistError
from synergist.sim import rig_pose as RP

RNG = np.random.default_rng(7)


def _bone_rest(head, tail, roll):
    """Rest rotation (columns x, y, z) of a bone from head to tail with an arbitrary roll (rad)."""
    y = (tail - head) / np.linalg.norm(tail - head)
    ref = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(y, ref)
    x /= np.linalg.norm(x)
    x = Rotation.from_rotvec(roll * y).apply(x)
    return np.column_stack([x, y, np.cross(x, y)])


def make_rig(pose="T", facing=(0.0, -1.0, 0.0), clavicle=True, knuckles=True, bend=0.0):
    """A right arm in armature space: chest up (+Z), facing ``facing``; pose T, A or down."""
    fwd = np.asarray(facing, dtype=float)
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(fwd, up)  # X = Y x Z -> Z = X x Y
    chest = (np.array([0.0, 0.0, 1.2]), np.array([0.0, 0.0, 1.4]))
    el = {"T": 0.0, "A": np.radians(45), "down": np.radians(88)}[pose]
    arm_dir = np.cos(el) * right - np.sin(el) * up
    sho = chest[1] + 0.03 * right
    gh = sho + 0.15 * right
    elbow = gh + 0.3 * arm_dir
    fdir = Rotation.from_rotvec(-bend * np.cross(fwd, arm_dir)).apply(arm_dir) if bend else arm_dir
    wrist = elbow + 0.25 * fdir
    tip = wrist + 0.08 * fdir
    rolls = RNG.uniform(-np.pi, np.pi, 5)
    M_chest = _bone_rest(*chest, rolls[0])
    bones = {}
    parent, parent_seg = M_chest, None
    chain = [("clavicle", sho, gh)] if clavicle else []
    chain += [("humerus", gh, elbow), ("forearm", elbow, wrist), ("hand", wrist, tip)]
    for k, (seg, h, t) in enumerate(chain):
        M = _bone_rest(h, t, rolls[k + 1])
        bones[seg] = RP.BoneRest(seg, M, h, t, parent, parent_seg)
        parent, parent_seg = M, seg
    kn = None
    if knuckles:  # palms down: radial (index side) forward
        kn = (tip + 0.02 * fwd, tip - 0.02 * fwd)
    return RP.rest_arm(bones, chest=chest, knuckles=kn, chest_rest=M_chest)


def random_angles(T=50):
    lo = np.radians([-40, 10, -60, 5, 0, -50, -15])
    hi = np.radians([120, 150, 60, 140, 170, 50, 25])
    return {d: RNG.uniform(lo[i], hi[i], T) for i, d in enumerate(RP.ISB_DOFS)}


@pytest.mark.parametrize("pose,kind", [("T", "T-pose"), ("A", "A-pose"), ("down", "arms down")])
@pytest.mark.parametrize("facing", [(0.0, -1.0, 0.0), (1.0, 0.0, 0.0)])
def test_rest_pose_detected_and_round_trip(pose, kind, facing):
    rest = make_rig(pose, facing)
    assert rest.pose_kind == kind
    a = random_angles()
    local = RP.local_rotations(rest, a)
    back = RP.measure(rest, RP.posed(rest, local))
    for d in RP.ISB_DOFS:
        err = np.angle(np.exp(1j * (back[d] - a[d])))
        assert np.max(np.abs(err)) < 1e-8, d


def test_t_pose_rest_angles_and_identity_at_rest():
    rest = make_rig("T")
    deg = {k: np.degrees(v) for k, v in rest.rest_angles.items()}
    assert abs(deg["shoulder_elevation"] - 90) < 1e-6 and abs(deg["shoulder_plane"]) < 1e-6
    assert abs(deg["elbow_flexion"]) < 1e-6 and abs(deg["forearm_pronation"] - 90) < 1e-6  # palms down
    at_rest = {k: np.array([v]) for k, v in rest.rest_angles.items()}
    for seg, L in RP.local_rotations(rest, at_rest).items():
        assert np.allclose(L[0], np.eye(3), atol=1e-9), seg  # the rest pose is the rig's rest


def test_flexion_moves_the_forearm_forward_on_any_rig():
    """Physical meaning, not just a round trip: elbow flexion 90 deg with the humerus in its
    rest orientation points the forearm along the thorax's forward axis."""
    for pose in ("T", "A", "down"):
        for facing in ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0)):
            rest = make_rig(pose, facing)
            a = {k: np.array([v]) for k, v in rest.rest_angles.items()}
            a["elbow_flexion"] = np.array([np.pi / 2])
            P = RP.posed(rest, RP.local_rotations(rest, a))
            fore_dir = P["forearm"][0][:, 1]  # bone Y = head -> tail, distal
            assert fore_dir @ np.asarray(facing) > 0.999, (pose, facing)
            # and 90 deg forward flexion of the shoulder points the humerus forward
            b = {d: np.array([0.0]) for d in RP.ISB_DOFS}
            b.update(shoulder_plane=np.array([np.pi / 2]), shoulder_elevation=np.array([np.pi / 2]))
            P = RP.posed(rest, RP.local_rotations(rest, b))
            assert P["humerus"][0][:, 1] @ np.asarray(facing) > 0.999


def test_long_axis_angle_is_the_flexion():
    rest = make_rig("T", knuckles=False)
    a = random_angles()
    P = RP.posed(rest, RP.local_rotations(rest, a))
    flex = RP.long_axis_angle(P["humerus"][:, :, 1], P["forearm"][:, :, 1])
    assert np.max(np.abs(flex - a["elbow_flexion"])) < 1e-9


def test_bent_rest_elbow_is_a_flexion_and_clavicle_moves_the_arm_chain():
    rest = make_rig("A", bend=np.radians(20))
    assert abs(np.degrees(rest.rest_angles["elbow_flexion"]) - 20) < 1e-6
    a = random_angles(5)
    D = Rotation.from_euler("X", np.radians(np.linspace(0, 20, 5))[:, None]).as_matrix()
    local = RP.local_rotations(rest, a, clavicle=D)
    back = RP.measure(rest, RP.posed(rest, local))
    assert np.max(np.abs(back["elbow_flexion"] - a["elbow_flexion"])) < 1e-9
    assert not np.allclose(local["clavicle"][-1], np.eye(3))  # the clavicle turned...
    assert np.max(np.abs(back["shoulder_elevation"] - a["shoulder_elevation"])) < 1e-9  # ...the humerus compensates


def test_mobl_relations_invert():
    q = RNG.uniform(-1, 1, (20, 7))
    assert np.allclose(RP.mobl_from_isb(RP.isb_from_mobl(q)), q)
    a = RP.isb_from_mobl(np.zeros((1, 7)))
    assert abs(a["forearm_pronation"][0] - np.pi / 2) < 1e-12  # MoBL 0 = neutral = ISB 90 deg


def test_gaps_and_bad_input():
    a = random_angles(10)
    a["elbow_flexion"][3:5] = np.nan
    filled, n = RP.fill_gaps(a)
    assert n == 2 and np.all(np.isfinite(filled["elbow_flexion"]))
    a["wrist_flexion"][:] = np.nan
    with pytest.raises(SynergistError, match="wrist_flexion"):
        RP.fill_gaps(a)
    with pytest.raises(SynergistError, match="T x 7"):
        RP.isb_from_mobl(np.zeros((3, 6)))
    rest = make_rig("T")
    bones = dict(rest.bones)
    del bones["forearm"]
    with pytest.raises(SynergistError, match="forearm"):
        RP.rest_arm(bones)


def _mirror_rig(rest_r):
    """The left arm of a symmetric rig (x -> -x mirror of make_rig's facing -Y right arm), with
    its own random rolls: (bones, chest, knuckles, chest_rest)."""
    S = np.diag([-1.0, 1.0, 1.0])
    bones = {}
    parent, parent_seg = None, None
    for seg in RP.SEGMENTS:
        if seg not in rest_r.bones:
            continue
        b = rest_r.bones[seg]
        h, t = S @ b.head, S @ b.tail
        M = _bone_rest(h, t, RNG.uniform(-np.pi, np.pi))
        bones[seg] = RP.BoneRest(seg + ".L", M, h, t, np.eye(3) if parent is None else parent, parent_seg)
        parent, parent_seg = M, seg
    chest = (S @ rest_r.chest[0], S @ rest_r.chest[1])
    return bones, chest


def test_a_left_arm_is_posed_as_the_mirror_image_of_the_right():
    rest_r = make_rig("A", knuckles=False)
    bones_l, chest_l = _mirror_rig(rest_r)
    rest_l = RP.mirrored(bones_l, chest=chest_l)
    assert rest_l.pose_kind == "A-pose" and rest_l.mirror is not None
    a = random_angles(30)
    local_l = RP.unmirror_local(rest_l, RP.local_rotations(rest_l, a))
    # pose the real left bones by the forward chain and read them back through the mirror
    real = RP.RestArm(bones_l, {}, {}, "")
    P_l = RP.posed(real, local_l)
    back = RP.measure(rest_l, {k: RP.mirror_pose(rest_l, v) for k, v in P_l.items()})
    for d in RP.ISB_DOFS:
        assert np.max(np.abs(np.angle(np.exp(1j * (back[d] - a[d]))))) < 1e-8, d
    # the left forearm points where the right one would, mirrored (x -> -x)
    P_r = RP.posed(rest_r, RP.local_rotations(rest_r, a))
    S = np.diag([-1.0, 1.0, 1.0])
    for seg in RP.ARM_SEGMENTS:
        np.testing.assert_allclose(P_l[seg][:, :, 1], (S @ P_r[seg][:, :, 1].T).T, atol=1e-9)
