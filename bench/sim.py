"""Benchmark of the arm simulation (prints medians; run: .venv/bin/python bench/sim.py).

1. one 2 s demo throw (T = 200 samples at 100 Hz, 1990 physics steps of 1 ms) with
   ``sim.thesis.simulate.simulate`` on one core, beside the floors over the same model: a bare
   Python loop of ``mujoco.mj_step`` and one ``mujoco.rollout`` call on the calling thread;
2. batched rollouts (``simulate_batch``, persistent Rollout with 2 threads) in physics
   steps per second, beside ``mujoco.rollout`` with one thread on the same batch;
3. one parameter adaptation (Eq 4.8) from +/-30 % perturbed parameters.
Targets (issue 5): throw <= 6 ms, batch >= 0.8 M steps/s on two cores, adaptation <= 30 s.
"""

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the folder holding the package

import mujoco  # noqa: E402
import mujoco.rollout  # noqa: E402

from synergist.demo import data as demo_data  # noqa: E402
from synergist.sim.thesis import adapt, description, model, simulate  # noqa: E402
from synergist.demo import targets as demo_targets  # noqa: E402

REPEATS = 30


def median_s(fn, repeats=REPEATS):
    """Median wall time (s) of fn(); the median CPU time of this process is kept in CPU[-1]
    (on a shared machine wall time includes waiting for a core, CPU time does not)."""
    fn()  # warm-up
    ts, cs = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    CPU.append(float(np.median(cs)))
    return float(np.median(ts))


CPU = []


def main():
    seed = 0
    W, trials = demo_data.make_trials(seed=seed)
    trial = trials[-1]
    arm = model.build_model(description.default_description())
    a = simulate.activations_from_synergies(W, trial["C"])
    q = demo_targets.target_angles(W, trial["C"])
    T = a.shape[0]
    nstep = (T - 1) * 10
    print(f"# bench/sim.py  mujoco {mujoco.__version__}  cpus {os.cpu_count()}  seed {seed}  "
          f"throw {T} samples = {nstep} steps of {arm.opt.timestep * 1e3:g} ms")

    # 1. one throw, one core
    t_sim = median_s(lambda: simulate.simulate(arm, a, q0=q[0]))
    data = mujoco.MjData(arm)
    ctrl_steps = np.repeat(a[:-1], 10, axis=0)

    def python_loop():
        mujoco.mj_resetData(arm, data)
        data.qpos[:] = q[0]
        data.act[:] = a[0]
        for k in range(nstep):
            data.ctrl[:] = ctrl_steps[k]
            mujoco.mj_step(arm, data)

    t_loop = median_s(python_loop, 10)
    state0 = np.empty((1, mujoco.mj_stateSize(arm, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    mujoco.mj_getState(arm, data, state0[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    single = mujoco.rollout.Rollout(nthread=0)
    ctrl1 = ctrl_steps[None]
    t_roll = median_s(lambda: single.rollout(arm, data, state0, ctrl1))
    c_sim, c_loop, c_roll = CPU[-3:]
    print("median wall (median CPU) per 2 s throw, one core:")
    print(f"throw  simulate()            {t_sim * 1e3:7.2f} ms ({c_sim * 1e3:5.2f})  target <= 6 ms; "
          f"realtime x{(T - 1) / 100 / t_sim:.0f}")
    print(f"throw  python mj_step loop   {t_loop * 1e3:7.2f} ms ({c_loop * 1e3:5.2f})  simulate / loop = {t_sim / t_loop:.2f}")
    print(f"throw  mujoco.rollout 1 call {t_roll * 1e3:7.2f} ms ({c_roll * 1e3:5.2f})  simulate / rollout = "
          f"{t_sim / t_roll:.2f}")

    # 2. batched rollouts
    B = 64
    rng = np.random.default_rng(seed)
    batch = np.clip(a[None] * rng.uniform(0.8, 1.2, (B, 1, 6)), 0, 1)
    t_b2 = median_s(lambda: simulate.simulate_batch(arm, batch, q0=q[0], threads=2), 10)
    t_b1 = median_s(lambda: simulate.simulate_batch(arm, batch, q0=q[0], threads=1), 10)
    datas = [mujoco.MjData(arm)]
    ctrlB = np.repeat(batch[:, :-1], 10, axis=1)
    stateB = np.repeat(state0, B, axis=0)
    t_rb1 = median_s(lambda: single.rollout(arm, datas, stateB, ctrlB), 10)
    steps = B * nstep
    c_b2, c_b1, c_rb1 = CPU[-3:]
    print(f"batch of {B} throws, physics steps/s by wall time (per CPU-second):")
    print(f"batch  simulate_batch 2 thr  {steps / t_b2 / 1e6:7.3f} M/s ({steps / c_b2 / 1e6:5.3f})  target >= 0.8 M/s")
    print(f"batch  simulate_batch 1 thr  {steps / t_b1 / 1e6:7.3f} M/s ({steps / c_b1 / 1e6:5.3f})  "
          f"2 thr / 1 thr = {t_b1 / t_b2:.2f}")
    print(f"batch  mujoco.rollout 1 thr  {steps / t_rb1 / 1e6:7.3f} M/s ({steps / c_rb1 / 1e6:5.3f})  "
          f"2 thr / floor = {t_rb1 / t_b2:.2f}")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores (other processes share them)")

    # 3. adaptation
    if "--no-adapt" not in sys.argv:
        start = adapt.perturb(description.default_description(), 0.3, seed=seed)
        res = adapt.adapt(start, W, trial["C"], q, seed=seed)
        r2s = ", ".join(f"{k} {v:.4f}" for k, v in res.r2_after.items())
        rollouts = sum(v["rollouts"] for v in res.per_dof.values())
        print(f"adapt  +/-30 % start         {res.seconds:7.2f} s   (target <= 30 s; {rollouts} rollouts; r2 {r2s})")


if __name__ == "__main__":
    main()
