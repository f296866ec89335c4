"""analysis/metrics.py: the one r^2, VAF and cross-correlation, and that every caller uses it."""

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from synergist.analysis import metrics, nmf, stats
from synergist.errors import SynergistError
from synergist.sim.thesis import optimise, simulate
from synergist.sim import xcorr


def test_r2_by_hand_about_the_target_mean():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    p = np.array([1.5, 2.0, 2.5, 4.0])
    sse, sst = 0.25 + 0 + 0.25 + 0, 1.5 ** 2 + 0.5 ** 2 + 0.5 ** 2 + 1.5 ** 2
    assert metrics.r2(p, y) == pytest.approx(1 - sse / sst)
    assert metrics.vaf(p, y) == pytest.approx(1 - sse / float(np.sum(y * y)))
    assert metrics.r2(y, y) == 1.0 and metrics.r2(np.full(4, y.mean()), y) == pytest.approx(0.0)
    assert metrics.r2(-y, y) < 0  # worse than the mean


def test_constant_target_has_the_documented_value():
    y = np.full(5, 0.7)
    assert metrics.r2(y, y) == 1.0
    assert metrics.r2(y + 0.01, y) == 0.0
    assert metrics.vaf(np.zeros(3), np.zeros(3)) == 1.0 and metrics.vaf(np.ones(3), np.zeros(3)) == 0.0
    q = np.column_stack([np.linspace(0, 1, 6), np.full(6, 0.3), np.linspace(1, 0, 6)])
    sim = q.copy()
    sim[:, 1] += 0.001  # the constant DoF missed by a hair
    for out in (simulate.r2(sim, q), optimise.r2_at(sim, np.arange(6), q),
                metrics.r2_columns(sim, q, ("shoulder", "elbow", "wrist"))):
        assert out == {"shoulder": 1.0, "elbow": 0.0, "wrist": 1.0}


def test_axis_grand_mean_vs_per_row():
    rng = np.random.default_rng(0)
    A = rng.random((3, 50)) + np.array([[0.0], [5.0], [10.0]])
    P = A + 0.05 * rng.standard_normal(A.shape)
    per_row = metrics.r2(P, A, axis=1)
    assert per_row.shape == (3,)
    for i in range(3):
        assert per_row[i] == pytest.approx(metrics.r2(P[i], A[i]))
    assert metrics.r2(P, A) > per_row.max()  # the grand mean makes SST (and r^2) larger here
    with pytest.raises(SynergistError, match="differ in shape"):
        metrics.r2(P[:2], A)


def test_nmf_quality_uses_the_same_definitions():
    rng = np.random.default_rng(1)
    W, C = rng.random((4, 2)), rng.random((2, 30))
    A = W @ C + 0.02 * rng.random((4, 30))
    q = nmf.quality(A, W, C)
    assert q["r2"] == pytest.approx(metrics.r2(W @ C, A))
    assert q["vaf"] == pytest.approx(metrics.vaf(W @ C, A))
    np.testing.assert_allclose(q["r2_muscle"], metrics.r2(W @ C, A, axis=1))
    np.testing.assert_allclose(q["vaf_muscle"], metrics.vaf(W @ C, A, axis=1))


def test_one_lag_sign_everywhere():
    t = np.arange(120.0)
    early = np.exp(-0.5 * ((t - 50) / 6) ** 2)
    late = np.exp(-0.5 * ((t - 58) / 6) ** 2)  # early delayed by 8 samples
    lags, r = metrics.xcorr(early, late)
    assert lags[np.argmax(r)] == 8
    assert metrics.xcorr_peak(early, late, rate_hz=100.0)["lag_s"] == pytest.approx(0.08)
    assert xcorr.xcorr_peak(early, late, 100.0)["lag_s"] == pytest.approx(0.08)  # sim/xcorr.py
    assert stats.xcorr_peak(early, late)[1] == pytest.approx(8 / 120)  # analysis/stats.py
    lags_s, r_sim = xcorr.xcorr(early, late, 100.0)
    np.testing.assert_array_equal(r_sim, r)
    np.testing.assert_array_equal(lags_s, lags / 100.0)
    # by hand at one lag: sum_n x(n) y(n + k)
    k = 3
    assert r[list(lags).index(k)] == pytest.approx(
        np.sum(early[:-k] * late[k:]) / np.sqrt(np.sum(early ** 2) * np.sum(late ** 2)))


# --- no second r^2: a scan of the source for 1 - SSE / SST written anywhere but metrics.py ---

ROOT = Path(__file__).resolve().parents[2]
SCANNED = ("sim", "workflows", "analysis", "addon", "cli", "operators", "panels", "demo")
METRICS = ROOT / "analysis" / "metrics.py"
# names that say "a sum of squares" (sse, ss_tot, sst, ss, ss_res, var, cost, ...)
_SUMSQ_NAME = re.compile(r"(^|_)(ss\w*|sum_?sq\w*|var|variance|cost|energy)($|_)", re.IGNORECASE)
_SUMSQ_CALLS = {"sum", "nansum", "var", "nanvar", "dot", "vdot", "inner", "square", "norm", "einsum"}


def _sum_of_squares(node):
    """Whether an expression involves a sum of squares: a square (``** 2``, ``x * x``), a
    sum / var / dot / norm call, or a name that says so."""
    for n in ast.walk(node):
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow) and \
                isinstance(n.right, ast.Constant) and n.right.value == 2:
            return True
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Mult) and ast.dump(n.left) == ast.dump(n.right):
            return True
        if isinstance(n, ast.Call):
            f = n.func
            if (f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")) in _SUMSQ_CALLS:
                return True
        if isinstance(n, ast.Name) and _SUMSQ_NAME.search(n.id) or \
                isinstance(n, ast.Attribute) and _SUMSQ_NAME.search(n.attr):
            return True
    return False


def _unwrap(node):
    """The expression inside ``float(...)`` / ``np.float64(...)`` wrappers."""
    while isinstance(node, ast.Call) and len(node.args) == 1 and \
            (getattr(node.func, "id", None) or getattr(node.func, "attr", None)) in ("float", "float64", "asarray"):
        node = node.args[0]
    return node


def _r2_formulas(source, filename="<src>"):
    """Line numbers of r^2 / VAF formulas in ``source``: ``1 - A / B`` (also ``1.0 - float(A) / B``)
    with a sum of squares in A or B, and ``(B - A) / B`` over a sum of squares B."""
    found = []
    for n in ast.walk(ast.parse(source, filename=filename)):
        if not (isinstance(n, ast.BinOp) and (isinstance(n.op, ast.Sub) or isinstance(n.op, ast.Div))):
            continue
        if isinstance(n.op, ast.Sub) and isinstance(n.left, ast.Constant) and n.left.value == 1:
            div = _unwrap(n.right)
            if isinstance(div, ast.BinOp) and isinstance(div.op, ast.Div) and \
                    (_sum_of_squares(div.left) or _sum_of_squares(div.right)):
                found.append(n.lineno)
        elif isinstance(n.op, ast.Div) and isinstance(n.left, ast.BinOp) and isinstance(n.left.op, ast.Sub) \
                and ast.dump(n.left.left) == ast.dump(n.right) and _sum_of_squares(n.right):
            found.append(n.lineno)
    return found


def test_the_scan_sees_r2_formulas():
    """The scan below can fail: it finds the formulas the code held before issue 17 and
    metrics.py's own, and passes calls into metrics."""
    old = [
        "out[name] = 1.0 - float(np.sum((a[:, i] - b[:, i]) ** 2)) / ss_tot if ss_tot > 1e-12 else float('nan')",
        "out[name] = 1.0 - float(np.sum((q[:, j] - ref[:, j]) ** 2)) / ss if ss > 0 else 1.0",
        "r2_iso = lambda x: 1.0 - float(np.sum(problem.residual(x[:, None]) ** 2)) / ss_tot",
        "ok = 1.0 - best_cost / ss_tot >= tol_r2",
        "r = 1 - np.sum(e * e) / np.sum(d * d)",
        "r = 1 - np.var(pred - y) / np.var(y)",
        "r = (sst - sse) / sst",
        "r = 1 - ((p - y) ** 2).sum() / ((y - y.mean()) ** 2).sum()",
    ]
    for line in old:
        assert _r2_formulas(line), line
    assert _r2_formulas(METRICS.read_text())  # metrics.py's own, the one allowed
    for line in ("r = metrics.r2(p, y)", "g = 1 - 0.5 * ((1 - l) / (1 - a)) ** 2", "f = 1.0 - gamma",
                 "s = (tau_act * (1 - ea) - tau_ne * (1 - en)) / (tau_act - tau_ne)", "x = 1 - k / n"):
        assert not _r2_formulas(line), line


def test_no_r2_outside_metrics():
    """Every r^2 (and VAF) comes from analysis/metrics.py: no 1 - SSE / SST elsewhere."""
    files = [p for d in SCANNED for p in sorted((ROOT / d).rglob("*.py")) if p != METRICS]
    assert len(files) > 100 and ROOT / "sim" / "cmc.py" in files
    offenders = [f"{p.relative_to(ROOT)}:{line}" for p in files
                 for line in _r2_formulas(p.read_text(), str(p))]
    assert offenders == [], "r^2 written outside analysis/metrics.py (call metrics.r2 / r2_columns / r2_from_sse)"


def test_constant_target_is_the_same_on_every_arm():
    """The MyoArm and the feedback pass use the one rule (they returned NaN or 1.0 before)."""
    from synergist.sim import cmc
    from synergist.sim.myoarm import optimise as myo_optimise, simulate as myo_simulate
    from synergist.sim.myoarm.spec import DOFS

    q = np.column_stack([np.linspace(0, 1, 6) * (k + 1) for k in range(len(DOFS))])
    q[:, 2] = 0.3  # a DoF held still in the target
    sim = q + 0.001 * (np.arange(len(DOFS)) == 2)
    want = {d: (0.0 if i == 2 else 1.0) for i, d in enumerate(DOFS)}
    assert myo_simulate.r2(sim, q) == want
    assert myo_optimise.r2_at(sim, np.arange(6), q) == want
    assert cmc._r2(sim, q, DOFS) == want
    assert cmc._r2(q, q, DOFS) == {d: 1.0 for d in DOFS}
    assert metrics.r2_from_sse(0.0, q[:, 2]) == 1.0 and metrics.r2_from_sse(1e-9, q[:, 2]) == 0.0
    assert metrics.r2_from_sse(float(np.sum((sim[:, 0] - q[:, 0]) ** 2)), q[:, 0]) == metrics.r2(sim[:, 0], q[:, 0])
