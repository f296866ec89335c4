"""Throw events besides release: foot plant of the lead (stride) foot (bpy-free).

The OpenBiomechanics definition: foot plant = the instant the lead-foot force plate's vertical
force reaches 100 % of body weight. Here, from a recording's force-plate channels ``Fz<n>``
(or ``Force.Fz<n>``; any sign convention, N): the lead plate is the one loaded last; body
weight is the median
total vertical force while the lead plate is still unloaded and someone stands on the plates
(> 100 N); foot plant is the first sample after the lead plate's first contact (> 20 N) where
its force reaches that weight. Without force plates, no foot plant is given (None).
"""

import re

import numpy as np

CONTACT_N = 20.0
STANDING_N = 100.0


def foot_plant(rec, before_s=None):
    """(time_s, info) of the lead foot's plant, or (None, reason); ``before_s`` bounds the search
    (e.g. the release time), in the recording's clock."""
    labels = list(rec.analog_labels or [])
    fz = [(lab, i) for i, lab in enumerate(labels) if re.search(r"(?i)(^|[^a-z])fz\s*\d+\s*$", lab)]
    if not fz or rec.analog.size == 0 or not rec.analog_rate:
        return None, "no force-plate Fz channels"
    F = np.abs(np.stack([rec.analog[i] for _, i in fz]))  # plates x samples, N
    if not np.all(np.isfinite(F)):
        return None, "non-finite force-plate samples"
    rate = float(rec.analog_rate)
    n = F.shape[1]
    stop = n if before_s is None else int(min(n, max(0, round((before_s - rec.t0_s) * rate))))
    first = [int(np.argmax(f[:stop] > CONTACT_N)) if np.any(f[:stop] > CONTACT_N) else None for f in F]
    loaded = [(k, s) for k, s in enumerate(first) if s is not None]
    if len(loaded) < 2:
        return None, "fewer than two loaded force plates before release"
    lead, contact = max(loaded, key=lambda ks: ks[1])
    total = F.sum(axis=0)[:contact]
    standing = total[total > STANDING_N]
    if standing.size < 0.05 * rate:
        return None, "nobody stands on the plates before the lead foot lands"
    weight = float(np.median(standing))
    reach = np.flatnonzero(F[lead, contact:stop] >= weight)
    if reach.size == 0:
        return None, f"the lead plate ({fz[lead][0]}) never reaches the body weight {weight:.0f} N"
    k = contact + int(reach[0])
    return rec.t0_s + k / rate, {"plate": fz[lead][0], "body_weight_N": weight,
                                 "contact_s": rec.t0_s + contact / rate}
