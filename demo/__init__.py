"""Everything the demo needs: synthetic data with planted synergies, the pipeline and its stages.

bpy-free: ``data`` (demo C3D files and ground truth), ``targets`` (the planted motion),
``study`` (a synthetic multi-subject study), ``core_stages`` (headless stages) and
``pipeline`` (the stage list and runner; imports bpy only to save the .blend). Blender:
``scene`` (the demo scene through the operators), ``blender_stages``, ``plots``.
"""
