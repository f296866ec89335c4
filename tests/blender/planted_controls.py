"""Test helper (real bpy): a controls object keyed with given synergies W (muscles x N) and
coefficients C (N x T) at the key indices ``key_idx`` (frames 1..T), weights constant."""

import bpy
import numpy as np

from synergist.addon.scene import controls as ctl
from synergist.addon.bridge import fcurves
from synergist.demo import data as demo_data


def key_planted_controls(W, C, key_idx, trial="T1", condition="7m"):
    obj = ctl.ensure_controls(bpy.context, "Demo", demo_data.MUSCLES, W.shape[1], W)
    act = ctl.trial_action(obj, trial, condition)
    fcurves.assign(obj, act)
    frames = 1.0 + np.arange(C.shape[1])
    for i in range(C.shape[0]):
        ctl.set_coefficient_keys(obj, act, i + 1, frames[key_idx], C[i, key_idx])
        for j, m in enumerate(demo_data.MUSCLES):
            ctl.set_weight_keys(obj, act, m, i + 1, [1.0], [W[j, i]])
    return obj, act
