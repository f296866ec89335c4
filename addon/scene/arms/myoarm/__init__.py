"""MyoArm's Blender services: Simulate (bake of its 7 DoF onto the rig), Adapt, Optimise."""
