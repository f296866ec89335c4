"""The one set of defaults shared by the command line and the Blender properties (bpy-free).

Every CLI option and every Blender property that has one of these settings reads its default
here, so the two give the same result on the same inputs (issue 11, item 6). Nothing here
imports bpy, numpy or the rest of the package.

Demo-only settings (:data:`DEMO`) apply to the embedded demo and never to real targets.
"""

from types import MappingProxyType

# Synergy extraction (analysis.pipeline.extract, `synergist extract`, Synergies panel).
EXTRACT = MappingProxyType({
    "n": "auto",            # number of synergies: "auto" (by the rule) or a whole number
    "n_max": 10,            # largest N of the sweep (and never more than the muscles)
    "rule": "slope",        # model-order rule (thesis: sharpest change of slope of r^2 vs N)
    "restarts": 20,         # seeded NMF restarts per N (best kept)
    "seed": 0,
    "channels": None,       # None: every channel that looks like EMG (analysis.channels)
    "rate_hz": 100.0,       # envelope rate (Hz)
})

# Muscle-parameter adaptation (sim.thesis.adapt.adapt, `synergist adapt`, Simulation panel).
ADAPT = MappingProxyType({
    "starts": 4,            # local-solver starts per DoF, from a seeded scatter search
    "scatter": 48,          # scatter-search candidates per DoF (one batch)
    "max_iter": 15,         # local-solver iterations per start
    "seed": 0,
})

# Coefficient optimisation, keyframe method (sim.thesis.optimise, `synergist optimise`, Optimisation panel).
OPTIMISE = MappingProxyType({
    "method": "keyframes",
    "key_step": 10,         # a c_i key every this many frames (and on the last frame)
    "reg_orig": 1e-2,       # weight of keeping c_i close to the start curves
    "reg_effort": 1e-4,     # weight of the effort term
    "max_iter": 100,        # solver iterations (at most)
    # stop when two successive iterations each lower the objective by less than this share of it:
    # 1e-3 stopped the shared EMG trial's solve early, at points 0.04 r^2 apart for inputs 1e-7
    # apart (float32 F-curves, NumPy 1.26 vs 2.3); at 1e-4 both reach the same minimum (84 iterations)
    "ftol": 1e-4,
    "weights": (1.0, 1.0, 1.0),  # per DoF: shoulder, elbow, wrist
    "seed": 0,
})

# The embedded demo only: its start arm is perturbed so adaptation has something to recover.
DEMO = MappingProxyType({
    "perturb": 0.3,         # +/- 30 % on F0, l_mr, r and q_r (sim.thesis.adapt.perturb)
})

# MyoArm's one default build (sim.myoarm.spec.Options fields over the spec's own; sim.arm.load_arm("myoarm"),
# the CLI's --model myoarm, whose --myoarm K=V replaces single keys, and the Blender add-on). The girdle is
# coupled (MoBL-ARMS's scapulohumeral rhythm): marker targets are thoracohumeral angles, and with a locked
# girdle the glenohumeral joint alone must reach them (at 110 deg of elevation the deltoid is then too short
# to hold the arm). Hand muscles out and a 5 ms step for speed; fingers locked, contacts off, the trunk base on
# (the spec's defaults).
MYOARM_BUILD = MappingProxyType({
    "girdle": "coupled",    # "coupled" | "locked"
    "hand_muscles": "none",  # "none" | "wrist" (extrinsic finger muscles kept)
    "timestep_s": 0.005,    # physics step (s)
    # myo-sim's shipped vmax (1.5 l_o/s on the 8 forearm and wrist muscles, 10 on the rest): with the source's
    # 10 everywhere (the motion build's, below), the Blender MyoArm From Motion test clip's elbow fell from
    # r^2 0.99 to 0.55-0.73 on bpy 4.2 / 4.5 / 5.2 (tests/blender/test_from_motion.py); kept until that holds
    "vmax": "myo-sim",
})

# The motion pipeline's changes over MYOARM_BUILD (`motion-synergies --model myoarm`, *From Motion*,
# `direct --model myoarm`): every arm DoF muscle-driven (only the trunk follows the recording), joint ranges
# that hold a pitch (sim.myoarm.spec.PITCH_RANGES_DEG: MoBL-ARMS's shoulder_rot and elbow ranges cut the
# recorded layback and elbow flexion), and the girdle locked: its inverse dynamics and static optimisation
# run on the arm's own coordinates (the coupled girdle's ten soft couplings slip by up to a degree, see
# tests/core/test_myoarm_motion.py). Athlete strength (bounded per-group F0 factors, sim.myoarm.strength)
# is fitted per motion on top of this build and written beside the synergies.
MYOARM_MOTION = MappingProxyType({
    "girdle": "locked",
    "kinematic": (),
    "ranges": "pitch",
    "vmax": "source",       # 10 l_o/s for every muscle, as MoBL-ARMS (sim.myoarm.spec.VMAX_L0_S)
})

# The thesis's protocol on MyoArm (METHOD.md section 6; `--protocol thesis`, never the default): everything
# kinematic but shoulder elevation, elbow and wrist flexion.
MYOARM_THESIS_PROTOCOL = ("elv_angle", "shoulder_rot", "pro_sup", "deviation")
MYOARM_PROTOCOLS = MappingProxyType({"all": (), "thesis": MYOARM_THESIS_PROTOCOL})

# Targets are low-passed once: the markers at analysis.angles.markers.DEFAULT_CUTOFF_HZ (20 Hz, a 2nd-order
# zero-phase Butterworth; the OpenBiomechanics pipeline low-passes its markers at 20 Hz); the MyoArm motion
# pipeline filters no second time (None): angles, rates and accelerations of one cubic spline. The thesis arm keeps its 10 Hz second pass (its three sagittal hinges cannot throw a pitch anyway:
# its report states the kinematic ceiling).
MOTION_CUTOFF_HZ = MappingProxyType({"thesis": 10.0, "myoarm": None})
