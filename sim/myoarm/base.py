"""The trunk's prescribed trajectory: recorded thorax pose -> the MyoArm base joints (bpy-free).

The base (``spec.BASE_DOFS``: slides x, y, z along the world axes, then hinges about the
body's z, x, y axes) carries the torso scaffold. Its pose is the recorded thorax's:
translation = recorded IJ - model IJ at rest (m), rotation R(t) = R_thorax(t) R_thorax0^T
(R_thorax: columns the ISB thorax axes X anterior, Y superior, Z right in the lab frame,
z up; R_thorax0 = ``spec.THORAX_AXES0``, the model's at rest), decomposed as intrinsic
Z-X-Y Euler angles (``scipy.spatial.transform.Rotation``), unwrapped over time. A cubic
spline through the (optionally zero-phase low-pass filtered) samples gives the base's
qpos, qvel and qacc at every physics step; the base actuators' controls
u = qacc + w^2 qpos + 2 w qvel make it follow them (see ``spec``).
"""

from .. import base as _shared
from ..base import BaseTrajectory, at_rest, pose  # noqa: F401  (shared with the thesis arm: sim/base.py)
from . import spec as Sp


def from_thorax(origin_m, axes, rate_hz, model_ij_m, cutoff_hz=10.0, ground_origin=True):
    """:class:`BaseTrajectory` from the recorded thorax (``sim.base.from_thorax`` with MyoArm's
    thorax axes at rest, ``spec.THORAX_AXES0``): ``origin_m`` (T x 3) IJ in the lab (m,
    z up), ``axes`` (T x 3 x 3) rotation matrices whose columns are the ISB thorax axes in
    the lab; ``model_ij_m`` (3,) the model's IJ at rest (``spec.base_point``). With
    ``ground_origin`` the horizontal lab position is moved so that the base starts above
    the world origin (gravity does not care where). ``cutoff_hz``: zero-phase 2nd-order
    Butterworth on the joint trajectories (None: unfiltered)."""
    return _shared.from_thorax(origin_m, axes, rate_hz, model_ij_m, Sp.THORAX_AXES0, cutoff_hz, ground_origin)
