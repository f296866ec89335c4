"""A point of the arm from full-physics states: position (m) and world linear velocity (m/s) (bpy-free).

Shared by both arms' ``hand(states)`` (``sim/thesis/arm.py``: the site ``hand_end``;
``sim/myoarm/arm.py``: the body ``2proxph_r``) and by ``sim/direct.py``.
"""

import mujoco
import numpy as np

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


def hand_kinematics(model, data, site, states, kind=mujoco.mjtObj.mjOBJ_SITE):
    """Position (..., 3) m and world linear velocity (..., 3) m/s of ``site`` (a site id, or a
    body id with ``kind`` mjOBJ_BODY) at full-physics ``states`` (..., nstate)."""
    states = np.asarray(states, dtype=float)
    flat = states.reshape(-1, states.shape[-1])
    pos = np.empty((flat.shape[0], 3))
    vel = np.empty((flat.shape[0], 3))
    res = np.zeros(6)
    for i, s in enumerate(flat):
        mujoco.mj_setState(model, data, s, _FULL)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        mujoco.mj_objectVelocity(model, data, kind, site, res, 0)
        pos[i] = data.site_xpos[site] if kind == mujoco.mjtObj.mjOBJ_SITE else data.xpos[site]
        vel[i] = res[3:]
    return pos.reshape(states.shape[:-1] + (3,)), vel.reshape(states.shape[:-1] + (3,))
