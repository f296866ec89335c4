"""``synergist version``: versions of Synergist and of the libraries it runs on."""

HELP = "print the Synergist, Blender, MuJoCo, SciPy and NumPy versions"


def add_arguments(parser):
    pass


def versions():
    import numpy
    import scipy

    from .. import __version__

    out = {"synergist": __version__, "numpy": numpy.__version__, "scipy": scipy.__version__}
    try:
        import mujoco

        out["mujoco"] = mujoco.__version__
    except ImportError:
        out["mujoco"] = "missing"
    try:
        import bpy

        out["blender"] = bpy.app.version_string
    except ImportError:
        out["blender"] = "missing"
    return out


def run(args):
    for key, value in versions().items():
        print(f"{key} {value}")
    return 0
