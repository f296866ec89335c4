"""``--model thesis|myoarm`` for ``simulate``, ``adapt`` and ``optimise`` (parsing and printing only).

With ``--model myoarm`` the verbs run MyoArm (``sim.arm.load_arm("myoarm")``) on a
recording: ``--targets FILE.c3d`` (markers: the 7 arm DoF and the trunk, via
``analysis.angles`` and ``sim.myoarm.targets``) driven by ``--emg FILE`` (its EMG -> ``--n``
synergies) or ``--synergies FILE`` (``synergist extract``'s JSON; its first trial's C when it
has the targets' length, else constant starting keys). ``--muscle-map`` is then a JSON/TOML
file (``sim.myoarm.muscle_map``). The work is ``workflows.myoarm_trial``:

- simulate: the EMG-driven, published MyoArm; r^2 per DoF, the muscle map;
- adapt: the bounded group scalings; r^2 before/after, every fitted value beside the published;
- optimise: adaptation and keyframe c_i optimisation on all 7 DoF (Table 4.2-style rows),
  ``--rounds`` rounds (the best reported), marching start on every round (lookahead 40 frames,
  24 screened candidate levels per window, two passes: ``workflows.myoarm_trial.run``'s defaults);
  a DoF that no synergy-driven muscle crosses is passive (weight 0.1 unless ``--dof-weights``
  names it; a printed note says so).

``--myoarm ...,protocol=thesis`` (METHOD.md section 6): elv_angle, shoulder_rot, pro_sup and
deviation follow the markers kinematically, shoulder_elv, elbow_flexion and flexion are
muscle-driven (``driven=``/``kinematic=`` name other splits, DoF joined by ``+``); the report
says which (``kinematic_dofs``, ``muscle_driven_dofs``, each table row's ``drive``).
"""

import json
from pathlib import Path

import numpy as np

from .. import defaults
from ..errors import SynergistError


# The CLI's MyoArm build: MyoArm's one default build, defaults.MYOARM_BUILD (coupled girdle, no hand
# muscles, 5 ms; the reasons are there); --myoarm K=V replaces single keys.
DEFAULT_BUILD = ",".join(f"{k}={v}" for k, v in defaults.MYOARM_BUILD.items())


def add_arguments(parser):
    from ..sim.arm import ARMS, DEFAULT_KIND

    g = parser.add_argument_group("arm model")
    g.add_argument("--model", choices=tuple(ARMS), default=DEFAULT_KIND,
                   help="arm model: thesis (three hinges, six muscles; default) or myoarm (MyoArm from myo-sim: "
                        "7 arm DoF, its published muscles, the trunk following the markers)")
    g.add_argument("--myoarm", default="", metavar="K=V,...",
                   help="MyoArm build options (sim.myoarm.spec.Options), each over the CLI's build "
                        f"{DEFAULT_BUILD}: girdle=coupled|locked, "
                        "hand_muscles=wrist|none, lock_fingers, contacts, timestep_s; "
                        "kinematic=DOF+DOF (those arm DoF follow the markers kinematically, the rest are "
                        "muscle-driven) or driven=DOF+DOF (the complement); protocol=thesis is "
                        "driven=shoulder_elv+elbow_flexion+flexion (METHOD.md section 6)")
    g.add_argument("--dof-weights", default=None, metavar="DOF=W,...",
                   help="MyoArm per-DoF weights, e.g. shoulder_elv=1,elbow_flexion=1,deviation=0.1 (default 1 each)")
    g.add_argument("--n", type=int, default=2, help="MyoArm with --emg: number of synergies (default 2)")
    g.add_argument("--rounds", type=int, default=2,
                   help="MyoArm optimise: rounds of adaptation then keyframe optimisation (default 2; the round "
                        "with the lowest objective is reported)")


def _pairs(text, what):
    out = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        if "=" not in item:
            raise SynergistError(f"{what}: {item!r} is not KEY=VALUE")
        k, v = (s.strip() for s in item.split("=", 1))
        out[k] = v
    return out


# protocol=NAME: the DoF it prescribes (the thesis's, METHOD.md section 6: defaults.MYOARM_THESIS_PROTOCOL)
PROTOCOLS = {"thesis": defaults.MYOARM_THESIS_PROTOCOL}


def _dof_list(text, what):
    from ..sim.myoarm.spec import DOFS

    out = tuple(filter(None, (s.strip() for s in text.split("+"))))
    for d in out:
        if d not in DOFS:
            raise SynergistError(f"--myoarm: {what} DoF {d!r} is not one of {', '.join(DOFS)}")
    return out


def _options(text):
    """Build options for ``load_arm("myoarm")``: ``text`` (K=V,...) over :data:`DEFAULT_BUILD`."""
    from ..sim.myoarm.spec import DOFS

    pairs = {**_pairs(DEFAULT_BUILD, "--myoarm"), **_pairs(text, "--myoarm")}
    driven = None
    if "protocol" in pairs:
        kin = PROTOCOLS.get(pairs["protocol"])
        if kin is None:
            raise SynergistError(f"--myoarm: protocol={pairs['protocol']!r}: the only protocol is "
                                 f"{', '.join(repr(p) for p in PROTOCOLS)}")
        pairs.pop("protocol")
        driven = tuple(d for d in DOFS if d not in kin)
    if "driven" in pairs:
        if driven is not None:
            raise SynergistError("--myoarm: give driven= or protocol=thesis, not both")
        driven = _dof_list(pairs.pop("driven"), "driven")
    if driven is not None:
        if "kinematic" in pairs:
            raise SynergistError("--myoarm: give kinematic= or driven=/protocol=, not both")
        if not driven:
            raise SynergistError("--myoarm: driven= names no DoF")
        pairs["kinematic"] = "+".join(d for d in DOFS if d not in driven)
    text = ",".join(f"{k}={v}" for k, v in pairs.items())
    conv = {"kinematic": lambda v: _dof_list(v, "kinematic"),"lock_fingers": lambda v: v.lower() in ("1", "true", "yes"), "contacts": lambda v: v.lower() in ("1", "true", "yes"),
            "base": lambda v: v.lower() in ("1", "true", "yes"), "timestep_s": float, "strength": _strength}
    out = {}
    for k, v in _pairs(text, "--myoarm").items():
        try:
            out[k] = conv.get(k, str)(v)
        except ValueError:
            raise SynergistError(f"--myoarm: {k}={v!r} is not a number") from None
    return out


def _strength(text):
    """'shoulder:3+elbow:2.5' -> (("elbow", 2.5), ("shoulder", 3.0)) (``spec.Options.strength``;
    the groups and the [1, 3] bound are checked there)."""
    out = {}
    for item in filter(None, text.split("+")):
        g, _, f = item.partition(":")
        out[g.strip()] = float(f)
    return tuple(sorted(out.items()))


def _weights(text):
    out = {}
    for k, v in _pairs(text, "--dof-weights").items():
        try:
            out[k] = float(v)
        except ValueError:
            raise SynergistError(f"--dof-weights: {k}={v!r} is not a number") from None
    return out


def _rounds(args):
    r = getattr(args, "rounds", 2)
    if not isinstance(r, int) or not 1 <= r <= 10:
        raise SynergistError(f"--rounds {r!r}: must be an integer from 1 to 10")
    return r


def _build_of(path):
    """The ``--myoarm`` text of the MyoArm build a synergies JSON was made on (``motion-synergies
    --model myoarm`` records it under motion.model.options), or '' (EMG synergies, unreadable)."""
    if not path:
        return ""
    try:
        from ..sim.myoarm.arm import MyoArm

        from ..analysis.json_file import read_json

        opts = read_json(path, "synergies")["motion"]["model"]
        if opts.get("model") != MyoArm.kind:  # synergies of another arm: no build to take over
            return ""
        opts = opts["options"]
        keys = ("girdle", "hand_muscles", "timestep_s", "lock_fingers", "contacts", "ranges", "vmax")
        text = [f"{k}={opts[k]}" for k in keys if k in opts]
        if opts.get("kinematic"):
            text.append("kinematic=" + "+".join(opts["kinematic"]))
        if opts.get("strength"):
            text.append("strength=" + "+".join(f"{g}:{f:g}" for g, f in opts["strength"]))
        return ",".join(text)
    except (SynergistError, OSError, ValueError, KeyError, TypeError, AttributeError):
        return ""  # _drive reports what is wrong with the file


def _drive(args, targets):
    from ..workflows import myoarm_trial as P

    if getattr(args, "emg", None) and getattr(args, "synergies", None):
        raise SynergistError("--model myoarm: give --synergies or --emg, not both")
    if getattr(args, "emg", None):
        ch, W, C, _ = P.synergies_from(args.emg, n=args.n, seed=args.seed)
        return ch, W, C, f"EMG of {args.emg}: {args.n} synergies"
    if not getattr(args, "synergies", None):
        raise SynergistError("--model myoarm: drive the arm with --emg FILE or --synergies FILE")
    from ..analysis import bounded_input as B
    from ..analysis.json_file import read_json

    syn = read_json(args.synergies, "synergies")  # bounded: size, nesting, number length
    try:
        ch, W = list(syn["muscles"]), np.asarray(syn["W"], dtype=float)
        trial = syn["trials"][0] if syn.get("trials") else None
        C = np.asarray(trial["C"], dtype=float) if trial else None
        rate = B.number(trial.get("rate", targets.rate_hz), f"{args.synergies}: trials[0].rate",
                        kind="rate_hz") if trial else targets.rate_hz
        t0 = B.number(trial.get("t0_s", 0.0), f"{args.synergies}: trials[0].t0_s", kind="time_s") if trial else 0.0
    except (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError) as exc:
        raise SynergistError(f"{args.synergies}: not a synergies JSON with muscles, W, trials[C] "
                             f"({' '.join(str(exc).split())})") from None
    if C is not None and rate > 0 and abs(rate - targets.rate_hz) > 1e-9:  # e.g. motion-synergies at 200 Hz
        t_src = t0 + np.arange(C.shape[1]) / rate
        t_dst = np.asarray(targets.t, dtype=float)
        if t_src[0] <= t_dst[0] + 1e-9 and t_src[-1] >= t_dst[-1] - 2.0 / targets.rate_hz:
            C = np.vstack([np.interp(t_dst, t_src, c) for c in C])
    if C is not None and abs(C.shape[1] - targets.q.shape[0]) > 2:
        return ch, W, None, (f"{args.synergies}: its trial has {C.shape[1]} frames, the targets "
                             f"{targets.q.shape[0]}: constant starting keys")
    return ch, W, C, f"synergies {args.synergies}"


def run(args, verb):
    """The ``--model myoarm`` branch of ``verb`` (simulate | adapt | optimise)."""
    from ..analysis import angles
    from ..sim.arm import load_arm
    from ..sim.myoarm import adapt as MA
    from ..sim.myoarm import optimise as MO
    from ..workflows import myoarm_trial as P
    from ..sim.myoarm import simulate as MS
    from ..sim.myoarm import targets as Tg

    if not getattr(args, "targets", None) or Path(args.targets).suffix.lower() != ".c3d":
        raise SynergistError(f"{verb} --model myoarm: give the markers' C3D with --targets FILE.c3d")
    map_file = getattr(args, "muscle_map", None)
    if map_file:  # a bad map file is refused before the arm is built or the targets read
        from ..sim.myoarm import muscle_map as MM

        MM.load_settings(map_file)
    build = args.myoarm or ""
    made_with = _build_of(getattr(args, "synergies", None)) if not build else ""
    if made_with:  # MyoArm's own synergies: run them on the build they were made on
        print(f"note: --myoarm {made_with} (the build {args.synergies} was made with; give --myoarm to override)")
        build = made_with
    options = _options(build)
    # the targets are read before the arm is built (seconds, hundreds of MB): a bad file fails first
    ja = angles.from_c3d(args.targets, side=getattr(args, "side", "auto") or "auto",
                         markers=getattr(args, "markers", None))
    arm = load_arm("myoarm", **options)
    tg = Tg.from_angles(ja, arm.model)
    ch, W, C, drive_note = _drive(args, tg)
    weights = _weights(args.dof_weights)
    report = {"verb": verb, "targets": str(args.targets), "drive": drive_note, "seed": args.seed}
    kin = tuple(arm.options.get("kinematic") or ())
    report["kinematic_dofs"] = list(kin)
    report["muscle_driven_dofs"] = [d for d in arm.dofs if d not in kin]
    print(f"muscle-driven: {', '.join(report['muscle_driven_dofs'])}; kinematic (from the markers): "
          f"{', '.join(kin) or 'none'}")
    if verb == "optimise":
        res = P.run(arm, ch, W, C, tg, weights=weights or None, key_step=getattr(args, "key_step", 10) or 10,
                    opt_iter=getattr(args, "max_iter", 10) or 10, threads=args.threads, seed=args.seed,
                    map_settings=map_file, remarch=True, rounds=_rounds(args), lookahead=40)
        for r in res["table"]:
            print(f"r2 {r['dof']} ({r['drive']}) before {r['r2_before']:.4f} adapted {r['r2_after_adaptation']:.4f} "
                  f"optimised {r['r2_after_optimisation']:.4f}")
        for d in res["passive_dofs"]:
            print(f"note: {d} is crossed by no muscle a synergy drives (only baselines): passive, weight "
                  f"{res['table'][list(arm.dofs).index(d)]['weight']:g} (give --dof-weights, or prescribe it with "
                  f"--myoarm kinematic=...)")
        print(f"seconds {res['seconds']['total']:.1f}")
        for k in ("q", "C", "W", "adapted_model"):
            res.pop(k)
        report.update(res)
    else:
        T = tg.q.shape[0]
        if C is None:
            C = np.full((W.shape[1], T), 0.2)
        T = min(T, C.shape[1])
        Wn, Cn, _ = P.normalise(W, C[:, :T])
        mmap = arm.muscle_map(ch, map_file)
        u = mmap.excitations(Wn, Cn)
        frames = tg.frames[tg.frames < T]
        base = tg.base
        if base is not None and base.n_frames != T:
            base = base.head(T)
        report.update(model=arm.summary(), muscle_map=mmap.report(), target_notes=tg.notes)
        if verb == "simulate":
            res = MS.simulate(arm.model, u, tg.rate_hz, tg.q[frames[0]], base=base)
            report["r2"] = MO.r2_at(res.q, frames, tg.q[frames])
            report["seconds"] = res.seconds
            for d, v in report["r2"].items():
                print(f"r2 {d} {v:.4f}")
        else:
            ad = MA.adapt(arm.model, u, tg.q[:T], tg.rate_hz, base=base, weights=weights or None,
                          max_iter=getattr(args, "max_iter", 6) or 6, threads=args.threads, seed=args.seed,
                          frames=frames)
            report.update(r2_before=ad.r2_before, r2_after=ad.r2_after, parameters=ad.report,
                          scalings=ad.scalings, seconds=ad.seconds)
            for d in ad.r2_after:
                print(f"r2 {d} before {ad.r2_before[d]:.4f} after {ad.r2_after[d]:.4f}")
            for h in ad.report["bounds_hit"]:
                print(f"note: bound hit: {h}")
    for row in report["muscle_map"]["not_mapped"]:
        print(f"note: channel {row['channel']} not mapped ({row['reason']})")
    for note in tg.notes:
        print(f"note: {note}")
    if args.out:
        p = Path(args.out)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(report, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    return 0


# --model K -> the verbs' run for an arm that has its own here (cli/simulate.py: run_verb); the thesis arm
# runs the verbs' own real/demo paths
ARM_RUNS = {"myoarm": run}
