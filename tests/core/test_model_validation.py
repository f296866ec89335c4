"""The arm description is data: names, text and numbers are checked, nothing reaches XML as text."""

import copy
import math

import mujoco
import pytest

from synergist.errors import SynergistError
from synergist.sim.thesis import description as D
from synergist.sim.thesis import model as Mo


def _one_line(exc):
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("arm description: ")
    return msg


@pytest.fixture()
def include_file(tmp_path):
    """A local XML file that would add a body named 'injected' to any model that includes it."""
    path = tmp_path / "evil.xml"
    path.write_text('<mujocoinclude><worldbody><body name="injected"><geom size="0.1"/></body>'
                    "</worldbody></mujocoinclude>")
    return path


def test_comment_injection_in_a_source_is_refused(include_file):
    d = D.default_description()
    D.muscle(d, "m3")["source"] = f'x --> <include file="{include_file}"/> <!-- y'
    for build in (Mo.build_model, Mo.to_mjcf, Mo.build_spec):
        with pytest.raises(SynergistError) as exc:
            build(d)
        msg = _one_line(exc)
        assert "muscles[2] (m3).source" in msg and "plain text" in msg


@pytest.mark.parametrize("where", ["segment", "emg", "kinematic", "source_passwd"])
def test_injected_names_are_refused(where, include_file):
    d = D.default_description()
    evil = f'a"/><include file="{include_file}"/><x y="'
    if where == "segment":
        d["segments"][0]["name"] = evil
        field = "segments[0].name"
    elif where == "emg":
        D.muscle(d, "m1")["emg"] = evil
        field = "muscles[0] (m1).emg"
    elif where == "kinematic":
        d = D.add_kinematic_dof(d, "abduction", axis=(1, 0, 0))
        d["kinematic_dofs"][0]["name"] = evil
        field = "kinematic_dofs[0].name"
    else:
        D.muscle(d, "m1")["source"] = '--> <include file="/etc/passwd"/>'
        field = "muscles[0] (m1).source"
    with pytest.raises(SynergistError) as exc:
        Mo.build_model(d)
    assert field in _one_line(exc)


def test_strings_are_data_even_past_validation(include_file):
    """Bypassing the check, the builder still never reads the file: the MjSpec takes the
    string as a comment, not as XML (the old text generator included the file's body)."""
    d = D.default_description()
    D.muscle(d, "m3")["source"] = f'x --> <include file="{include_file}"/> <!-- y'
    lr = {m["name"]: Mo.muscle_lengthrange(d, m["name"]) for m in d["muscles"]}
    model = Mo._spec(d, lr).compile()
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "injected") == -1
    assert model.nbody == 4  # world + three segments
    # what the old MJCF text generator did with the same string: the file's body appeared
    text = (f'<mujoco><!-- {D.muscle(d, "m3")["source"]} --><worldbody/></mujoco>')
    old_way = mujoco.MjModel.from_xml_string(text)
    assert mujoco.mj_name2id(old_way, mujoco.mjtObj.mjOBJ_BODY, "injected") >= 0


@pytest.mark.parametrize("path, value, field", [
    (("muscles", 0, "F0_N"), float("inf"), "muscles[0] (m1).F0_N"),
    (("muscles", 1, "F0_N"), -5.0, "muscles[1] (m2).F0_N"),
    (("muscles", 2, "l_o_m"), "0.1", "muscles[2] (m3).l_o_m"),
    (("muscles", 3, "tau_act_s"), True, "muscles[3] (m4).tau_act_s"),
    (("muscles", 4, "r_m"), 0.0, "muscles[4] (m5).r_m"),
    (("muscles", 5, "l_mr_m"), float("nan"), "muscles[5] (m6).l_mr_m"),
    (("segments", 1, "mass_kg"), 0.0, "segments[1].mass_kg"),
    (("segments", 2, "inertia_kg_m2"), [1e-3, float("nan"), 1e-3], "segments[2].inertia_kg_m2[1]"),
    (("segments", 0, "com_m"), 5.0, "segments[0].com_m"),
    (("dofs", 1, "range_rad"), [1.0, 0.5], "dofs[1].range_rad"),
    (("dofs", 2, "axis"), [0.0, 0.0, 0.0], "dofs[2].axis"),
    (("dofs", 0, "rest_angle_rad"), 1e9, "dofs[0].rest_angle_rad"),
    (("timestep_s",), 0.0, "timestep_s"),
    (("gravity_m_s2",), [0.0, 0.0], "gravity_m_s2"),
    (("muscle_curve", "fvmax"), 1.0, "muscle_curve.fvmax"),
    (("subject", "mass_kg"), math.inf, "subject.mass_kg"),
    (("settings", "joint_limits"), "yes", "settings.joint_limits"),
])
def test_every_number_is_checked(path, value, field):
    d = copy.deepcopy(D.default_description())
    target = d
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    with pytest.raises(SynergistError) as exc:
        D.validate(d)
    assert field in _one_line(exc)


def test_defaults_and_variants_validate():
    d = D.default_description(height_m=1.9, mass_kg=95.0)
    assert D.validate(d) is d
    D.validate(D.with_moment_arms(d, "wrapping"))
    D.validate(D.add_kinematic_dof(d, "abduction_2", axis=(1, 0, 0)))
    with pytest.raises(SynergistError, match="kinematic_dofs"):
        D.validate(D.add_kinematic_dof(d, "abduction", segment="forearm") | {"kinematic_dofs": [{"name": "elbow"}]})
