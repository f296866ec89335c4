"""A .blend whose stored arm description carries XML/comment injection (issue 10 item 6).

The adapted description lives in the file (``scene.synergist_sim.adapted_desc``). Opened
with Live on, the old MJCF text generator pasted a muscle's ``source`` into an XML comment, so
``--> <include file=...>`` made MuJoCo read a local file into the model. Now the description
is validated and the model built with MjSpec: the file is refused with one line and nothing
is read."""

import json

import bpy
import mujoco
import numpy as np

from synergist.addon.bridge import fcurves
from synergist.addon.scene import live, rig as demo_rig, simulate as simulate_scene
from synergist.demo import data as demo_data
from synergist.demo import targets as demo_targets
from synergist.errors import SynergistError
from synergist.sim.thesis import description as D

from planted_controls import key_planted_controls


def test_blend_with_injected_description_is_refused_on_open(tmp_path):
    evil = tmp_path / "evil.xml"
    evil.write_text('<mujocoinclude><worldbody><body name="injected"><geom size="0.1"/></body>'
                    "</worldbody></mujocoinclude>")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 100
    W, C = demo_data.planted_W(), demo_data.planted_C("7m", np.random.default_rng(0))[:, :60]
    rig = demo_rig.create_arm_rig("DemoArm", demo_data.segment_lengths())
    demo_rig.key_arm_angles(rig, fcurves.new_action("T1 mocap"), demo_targets.target_angles(W, C))
    scene.synergist.armature = rig
    key_planted_controls(W, C, np.arange(C.shape[1]))
    scene.frame_start, scene.frame_end = 1, C.shape[1]
    desc = D.default_description()
    D.muscle(desc, "m3")["source"] = f'Holzbaur --> <include file="{evil}"/> <!-- x'
    scene.synergist_sim.adapted_desc = json.dumps(desc)
    path = tmp_path / "crafted.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    simulate_scene._MODELS.clear()
    try:
        # the file says Live is on: opening it runs the live handler (on_load_post)
        bpy.context.scene.synergist_sim.live = True
        bpy.ops.wm.save_as_mainfile(filepath=str(path))
        bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
        err = live.last_error()
        assert err and "\n" not in err and "muscles[2] (m3).source" in err, err
        assert not simulate_scene._MODELS  # no model was built from it
        scene = bpy.context.scene
        try:
            simulate_scene.simulate_scene(scene)
        except SynergistError as exc:
            msg = str(exc)
        else:
            raise AssertionError("the crafted description was simulated")
        assert "\n" not in msg and "source" in msg and "plain text" in msg
        for model in simulate_scene._MODELS.values():
            assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "injected") == -1
    finally:
        bpy.context.scene.synergist_sim.live = False
        live.disable()
