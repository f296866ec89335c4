"""The thesis's arm (Cruz Ruiz 2016, Ch. 4), one room: description, MjSpec model, simulation,
parameter adaptation (Eq 4.8), key and per-step optimisation (Eq 4.9-4.13), wrapping moment
arms, joint-angle targets and its :class:`~.arm.ThesisArm` behind ``sim.arm.Arm`` (bpy-free)."""
