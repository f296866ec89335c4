"""Segment frames of the ISB recommendation and the glenohumeral centre (bpy-free).

Wu et al. 2005 (J Biomech 38:981-992), for a right arm; every frame is right-handed with X
forward, Y up (proximal) and Z to the right (lateral), returned as T x 3 x 3 rotation matrices
whose columns are the X, Y, Z axes in lab coordinates. A left arm is mirrored first
(:func:`mirror`) so the same construction applies and its angles read as a right arm's.

- thorax: Y from the midpoint of PX and T8 to the midpoint of IJ and C7; Z normal to the plane
  (IJ, C7, mid PX-T8), pointing right; X = Y x Z (forward).
- humerus (ISB option 1): Y from the midpoint of EL and EM to GH; X normal to the plane
  (EL, EM, GH), forward; Z = X x Y.
- humerus (ISB option 2, ``humerus_forearm_plane``): Y as option 1; Z normal to the plane of
  the humerus and forearm long axes, pointing right; X = Y x Z. With the elbow flexed, X is the
  forearm's direction: pitching biomechanics measures external rotation this way (the forearm
  about the humerus), and so does the OBP Visual3D model, whose elbow has no varus/valgus.
  Undefined with the elbow straight.
- forearm: Y from the wrist centre (the midpoint of RS and US) to the elbow centre (the midpoint
  of EL and EM); X normal to the plane (US, RS, elbow centre), forward; Z = X x Y. ISB puts the
  origin and the long axis at US; the styloid midpoint is Visual3D's and the OBP model's wrist
  centre, and on the shared pitches ISB's ulnar axis reads the elbow 8 deg less flexed than
  the dataset's values.
- hand: Y from the hand marker (the midpoint of HAND and HAND2 when both exist) to the midpoint
  of the styloids; X normal to the plane containing Y and the radial direction (HAND2 -> HAND,
  else US -> RS), forward (palmar); Z = X x Y. The ISB hand frame needs the 3rd metacarpal,
  which the usual marker sets do not carry: this is its marker-set approximation.

Glenohumeral centre (GH):

- ``offset``: the shoulder marker moved down the thorax's long axis by 0.17 x the
  bi-acromial width (the acromion-offset method of Rab, Petuskey & Bagley 2002, Gait Posture
  15:113-119, with the factor the OpenBiomechanics Visual3D model uses: RSJC = RSHO -
  0.17 * |RSHO - LSHO| along the thorax axis). With one shoulder marker only, the width is
  twice the shoulder marker's lateral distance from the thorax's mid-sagittal plane.
- ``score``: the functional centre of rotation of the upper-arm cluster relative to the
  thorax (SCoRE, Ehrig et al. 2006, J Biomech 39:2798-2809): the point fixed in both frames,
  by linear least squares over all frames. It needs markers fixed to the upper arm besides
  the epicondyles (``CLUSTER``) and enough shoulder motion.
- ``auto``: ``score`` when the trial allows it (at least 3 arm markers, rotation spread over
  two axes, a fit residual below 25 mm and a centre within 60 mm of the offset estimate),
  ``offset`` otherwise; the result says which was used and why.
"""

import numpy as np

from ...errors import SynergistError

RAB_FACTOR = 0.17
SCORE_MAX_RMS_M = 0.025
SCORE_MAX_SHIFT_M = 0.06


def _unit(v, what):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = v / n
    bad = np.isfinite(n[..., 0]) & (n[..., 0] < 1e-6)
    if bad.any():
        raise SynergistError(f"{what}: degenerate markers (axis of zero length at frame {int(np.argmax(bad)) + 1})")
    return out


def frame_from(y, z_hint, what):
    """Right-handed frames (T x 3 x 3, columns X Y Z) from a long axis Y and a lateral hint."""
    Y = _unit(y, what)
    X = _unit(np.cross(Y, z_hint), what)
    Z = np.cross(X, Y)
    return np.stack([X, Y, Z], axis=-1)


def mirror(p):
    """Mirror lab positions through the lab's y = 0 plane (a left arm then reads as a right)."""
    q = np.array(p, dtype=float)
    q[..., 1] *= -1.0
    return q


def thorax(C7, IJ, PX, T8):
    up = 0.5 * (IJ + C7) - 0.5 * (PX + T8)
    return frame_from(up, np.cross(up, C7 - IJ), "thorax")


def humerus(GH, EL, EM):
    return frame_from(GH - 0.5 * (EL + EM), EL - EM, "humerus")


def humerus_forearm_plane(GH, EL, EM, RS, US):
    elbow, wrist = 0.5 * (EL + EM), 0.5 * (RS + US)
    y = GH - elbow
    return frame_from(y, np.cross(y, elbow - wrist), "humerus (forearm plane)")


def forearm(EL, EM, RS, US):
    return frame_from(0.5 * (EL + EM) - 0.5 * (RS + US), RS - US, "forearm")


def hand(RS, US, HAND, HAND2=None):
    if HAND2 is not None:
        tip, radial = 0.5 * (HAND + HAND2), HAND - HAND2
    else:
        tip, radial = HAND, RS - US
    return frame_from(0.5 * (RS + US) - tip, radial, "hand")


def gh_offset(SHO, R_thorax, C7, IJ, SHO_other=None):
    """GH by the acromion offset (module docstring); returns (T x 3, width_m, how)."""
    if SHO_other is not None:
        width = float(np.nanmedian(np.linalg.norm(SHO - SHO_other, axis=1)))
        how = "bi-acromial width from both shoulder markers"
    else:
        lateral = np.einsum("ti,ti->t", SHO - 0.5 * (IJ + C7), R_thorax[:, :, 2])
        width = 2.0 * float(np.nanmedian(np.abs(lateral)))
        how = "bi-acromial width from twice the shoulder marker's distance to the mid-sagittal plane"
    if not np.isfinite(width) or not 0.15 <= width <= 0.7:
        raise SynergistError(f"glenohumeral centre: bi-acromial width {width:.3f} m is implausible "
                             "(expected 0.15-0.7 m); check the shoulder markers and units")
    return SHO - RAB_FACTOR * width * R_thorax[:, :, 1], width, how


def _rigid(P, ref):
    """Rotation (T x 3 x 3) and origin (T x 3) moving the reference cluster ``ref`` (n x 3) onto
    P (T x n x 3), by the SVD fit of Söderkvist & Wedin 1993 (Kabsch)."""
    rc = ref.mean(axis=0)
    pc = P.mean(axis=1)
    H = np.einsum("ni,tnj->tij", ref - rc, P - pc[:, None, :])
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("tij,tjk->tik", U, Vt)))
    D = np.zeros_like(H)
    D[:, 0, 0] = 1
    D[:, 1, 1] = 1
    D[:, 2, 2] = d
    R = np.einsum("tji,tjk,tlk->til", Vt, D, U)  # V D U^T
    return R, pc - np.einsum("tij,j->ti", R, rc)


def gh_score(R_thorax, o_thorax, cluster):
    """SCoRE centre: (GH T x 3, rms_m, spread) from the thorax frame and upper-arm markers.

    ``cluster``: T x n x 3 (n >= 3 markers on the upper arm, epicondyles included). Frames with
    a NaN are left out of the fit; ``spread`` is the second singular value of the humerus
    rotations' axis spread (rad-like, 0 for a single-axis motion).
    """
    ok = np.all(np.isfinite(cluster), axis=(1, 2)) & np.all(np.isfinite(R_thorax), axis=(1, 2))
    if ok.sum() < 20 or cluster.shape[1] < 3:
        return None, np.inf, 0.0
    ref = cluster[np.flatnonzero(ok)[0]]
    R_h, o_h = _rigid(cluster[ok], ref)
    Rt, ot = R_thorax[ok], o_thorax[ok]
    A = np.concatenate([Rt, -R_h], axis=2).reshape(-1, 6)
    b = (o_h - ot).reshape(-1)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    res = (A @ x - b).reshape(-1, 3)
    rms = float(np.sqrt(np.mean(np.sum(res ** 2, axis=1))))
    rel = np.einsum("tji,tjk->tik", Rt, R_h)  # humerus relative to thorax
    axes = rel.reshape(len(rel), 9)
    spread = float(np.linalg.svd(axes - axes.mean(axis=0), compute_uv=False)[1] / np.sqrt(len(rel)))
    gh = np.einsum("tij,j->ti", R_thorax, x[:3]) + o_thorax
    return gh, rms, spread
