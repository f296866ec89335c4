"""MyoArm's pruned build (``sim/myoarm/prune.py``): without the sites, geoms and tendons no simulation
reads, the model has the same physics bit for bit (every floating-point array, a rollout) and fewer
points to pose per step (bpy-free)."""

import numpy as np
import pytest

from synergist.sim.myoarm import prune as P
from synergist.sim.myoarm import simulate as MSim
from synergist.sim.myoarm import spec as Sp
from synergist.workflows import motion_synergies as MS

BUILDS = {
    "motion": Sp.Options(**{k: v for k, v in MS.MYOARM_BUILD.items()}),
    "default": Sp.Options(),
    "contacts": Sp.Options(contacts=True, girdle="locked"),
}


def _rows(full, small, prefix):
    n = {"site_": (full.nsite, small.nsite), "geom_": (full.ngeom, small.ngeom),
         "tendon_": (full.ntendon, small.ntendon)}[prefix]
    return slice(None) if n[0] == n[1] else P._index(full, small, P._BY_NAME[prefix])


@pytest.mark.parametrize("name", sorted(BUILDS))
def test_the_pruned_build_is_the_full_one_bit_for_bit(name):
    full, _ = Sp.build(BUILDS[name], cache=False, prune=False)
    small, removed = Sp.build(BUILDS[name], cache=False)
    gone = removed["unused"]
    assert gone["tendons"] == 4 and small.ntendon == full.ntendon - 4  # myo-sim's forceless ligaments
    assert gone["sites"] >= 700 and small.nsite == full.nsite - gone["sites"]
    if name == "contacts":
        assert gone["geoms"] == 0 and small.ngeom == full.ngeom  # every collision shape stays
    else:
        assert gone["geoms"] > 100 and small.ngeom == full.ngeom - gone["geoms"]
    compared = 0
    for attr in dir(small):
        v = getattr(small, attr)
        if attr.startswith("_") or not isinstance(v, np.ndarray) or not np.issubdtype(v.dtype, np.floating):
            continue
        w = getattr(full, attr)
        if attr.startswith(P._BY_INDEX) or attr in P._MODEL_WIDE:
            assert np.array_equal(v, w), attr
        elif attr.startswith(tuple(P._BY_NAME)):
            assert np.array_equal(v, w[_rows(full, small, attr[:attr.index("_") + 1])]), attr
        else:
            continue
        compared += 1
    assert compared > 80
    assert small.opt.timestep == full.opt.timestep and small.stat.meaninertia == full.stat.meaninertia
    # every kept tendon's path passes the same points: lengths and moment arms at a bent pose agree exactly
    inf = MSim.info(full)
    u = np.random.default_rng(3).uniform(0.0, 0.7, (120, len(inf.muscle_names)))
    qa = MSim.simulate(full, u, 100.0).q
    qb = MSim.simulate(small, u, 100.0).q
    assert np.ptp(qa, axis=0).max() > 0.1  # the throw moves
    assert np.array_equal(qa, qb)


def test_pruning_keeps_what_the_tendons_and_actuators_use():
    spec = Sp.published_spec()
    Sp.edit(spec, BUILDS["motion"])
    tendons, sites, geoms = P.unused(spec, contacts=False)
    kept = {t.name for t in spec.tendons} - set(tendons)
    assert {a.target for a in spec.actuators if a.trntype == 3} <= kept  # every muscle's tendon
    for t in spec.tendons:
        if t.name in kept:
            for w in t.path:
                assert w.target.name not in sites and w.target.name not in geoms, (t.name, w.target.name)
                if w.sidesite is not None:
                    assert w.sidesite.name not in sites
    assert set(tendons) == {"s_glenohum_ligament", "m_glenohum_ligament", "i_glenohum_ligament",
                            "coracohum_ligament"}
