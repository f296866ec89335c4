"""bpy-free simulation core: the MuJoCo arm model, simulation, adaptation, optimisation."""
