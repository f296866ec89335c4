"""MyoArm (myo-sim's MoBL-ARMS-derived right arm, 63 muscles) behind Synergist's arm interface.

Small modules: :mod:`.spec` builds and edits the MjSpec (locked fingers, contacts off, the
shoulder girdle coupled or locked, the kinematic trunk base) and compiles it; :mod:`.base`
turns a recorded thorax pose into the base's prescribed trajectory; :mod:`.simulate` runs
excitations through ``mujoco.rollout``; :mod:`.muscle_map` maps EMG channels onto MyoArm
muscles; :mod:`.targets` turns ISB angles from markers into MoBL-ARMS targets and the
trunk; :mod:`.adapt` fits bounded per-group scalings; :mod:`.optimise` fits the c_i keys
to the targets of all seven arm DoF; :mod:`.motion` its inverse dynamics and tracking;
:mod:`.arm` is :class:`~.arm.MyoArm`, all of it behind ``sim.arm.Arm``
(``workflows.myoarm_trial`` runs a whole trial). bpy-free.
"""
