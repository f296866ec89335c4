"""The Blender side of each arm, one room per arm (gather extras, bake)."""
