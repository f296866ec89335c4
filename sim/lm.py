"""mujoco.minimize's Levenberg-Marquardt with its rejected trial points evaluated ahead, in batches (bpy-free).

``mujoco.minimize.least_squares`` tries one point per regulariser rung: a rejected point raises mu
by ``mu_factor`` and tries again, one residual (one rollout) at a time. From a cold start it
climbs from mu = 0 through 1e-6 by 10^0.1 per rejection: on MyoArm's pitch refinement about 68
single throws before the first accepted step, on one core of two. :func:`least_squares` is the
same algorithm (Apache-2.0, mujoco 4.0.1's ``minimize.py``, quadratic norm, box bounds, a user
Jacobian, no column scaling), except that at each rung it also solves the next ``ahead - 1``
rungs' steps (``mju_boxQP``, cheap) and hands all of them to ``residual`` at once (n x ahead):
a batched residual rolls them out side by side on the machine's cores. It then takes the first
point in rung order that mujoco.minimize would have accepted, with the regulariser and the
warm-started subproblem solution it would have had, so the iterates are mujoco.minimize's bit
for bit (``tests/core/test_lm.py``); only the points past an accepted one are extra work.
"""

import mujoco
import mujoco.minimize as mjmin
import numpy as np

ARMIJO_C1 = 1e-2  # mujoco.minimize's sufficient-reduction constant


def least_squares(x0, residual, bounds, jacobian, mu_min=1e-6, mu_max=1e8, mu_factor=10.0 ** 0.1, xtol=1e-8,
                  gtol=1e-8, max_iter=100, iter_callback=None, ahead=2):
    """``mujoco.minimize.least_squares(x0, residual, bounds, jacobian, mu_min=, mu_max=,
    mu_factor=, xtol=, gtol=, max_iter=, iter_callback=)`` (its defaults), with ``ahead``
    regulariser rungs' trial points per residual call (1: one, as mujoco.minimize).
    ``residual(X)``: (n x B) -> (m x B) float64. Returns (x, trace) as mujoco.minimize."""
    if mu_factor <= 1:
        raise ValueError("mu_factor must be > 1.")
    ahead = max(1, int(ahead))
    norm = mjmin.Quadratic()
    n = x0.size
    x = x0.astype(np.float64).reshape((n, 1))
    dx = np.zeros((n, 1))
    scratch = np.zeros((n, n + 7))
    mu, n_reduc = np.float64(0.0), 0
    lo, hi = (np.asarray(b, dtype=float).reshape(n, 1) for b in bounds)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
        raise ValueError("bounds must be finite, lower < upper.")
    np.clip(x, lo, hi, out=x)
    if not np.all(np.isfinite(x)):
        raise ValueError("x0 must be finite.")

    def decrease(mu, n_reduc):
        dmu = (1 / mu_factor) ** (2 ** n_reduc)
        return (0.0 if mu * dmu < mu_min else mu * dmu), n_reduc + 1

    def increase(mu):
        return max(mu_min, mu_factor * mu), 0

    r = residual(x)
    if r.dtype != np.float64:
        raise ValueError("residual function must return float64 arrays.")
    trace, status = [], "max_iter"
    rnew, xnew = r, x
    for i in range(max_iter):
        y = norm.value(r)
        jac = jacobian(x, r)
        grad, hess = norm.grad_hess(r, jac)
        clamped = ((x == lo) & (grad > 0)) | ((x == hi) & (grad < 0))
        if np.linalg.norm(grad[~clamped]) <= gtol:
            status = "gtol"
            break
        dlower, dupper = lo - x, hi - x
        accepted = None
        while accepted is None and status == "max_iter":
            # the rungs mujoco.minimize would try in turn if each were rejected
            rungs, failed = [], False
            while len(rungs) < ahead and not failed:
                while True:  # increase mu until factorizable
                    n_free = mujoco.mju_boxQP(dx, scratch, None, hess + mu * np.eye(n), grad, dlower, dupper)
                    if n_free >= 0:
                        break
                    if mu >= mu_max:
                        failed = True
                        break
                    mu, n_reduc = increase(mu)
                if failed:
                    break
                rungs.append((mu, n_reduc, dx.copy(), scratch.copy()))
                if mu >= mu_max:
                    break  # rejected there, mujoco.minimize stops: no rung after it
                mu, n_reduc = increase(mu)
            if rungs:
                X = x + np.hstack([g[2] for g in rungs])
                R = residual(X)
                for j, (mu_j, nr_j, dx_j, sc_j) in enumerate(rungs):
                    r_j = np.ascontiguousarray(R[:, j:j + 1])  # a strided column sums in another order
                    ynew = norm.value(r_j)
                    reduction = y - ynew
                    armijo = reduction + ARMIJO_C1 * (grad.T @ dx_j).item() if np.isfinite(ynew) else -np.inf
                    if armijo >= 0:
                        accepted = j
                        mu, n_reduc = mu_j, nr_j
                        dx[...], scratch[...] = dx_j, sc_j  # the subproblem's warm start as it would be
                        xnew, rnew = X[:, j:j + 1].copy(), r_j
                        break
            if accepted is None:
                if failed:
                    status = "factorization"
                elif rungs[-1][0] >= mu_max:
                    status = "no_improvement"
        if status != "max_iter":
            break
        expected = -(grad.T @ dx + 0.5 * dx.T @ hess @ dx).item()
        ratio = reduction / expected if expected > 0 else 0.0
        dx_norm = np.linalg.norm(dx)
        trace.append(mjmin.IterLog(candidate=x, objective=y, reduction=reduction, regularizer=mu))
        if iter_callback is not None:
            iter_callback(trace)
        if dx_norm < xtol * (xtol + np.linalg.norm(x)):
            x, r = xnew, rnew
            status = "xtol"
            break
        if ratio > 0.75:
            mu, n_reduc = decrease(mu, n_reduc)
        elif ratio < 0.25:
            mu, n_reduc = increase(mu)
        x, r = xnew, rnew
    trace.append(mjmin.IterLog(candidate=x, objective=norm.value(r), reduction=np.float64(0.0), regularizer=mu))
    if iter_callback is not None:
        iter_callback(trace)
    return x.reshape(x0.shape), trace
