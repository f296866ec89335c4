"""The demo's pictures of the extraction and optimisation stages (``OUT/plots/*.png``).

bpy-free; uses ``analysis.plots`` (matplotlib, Agg).
The study stage writes its own figures under ``OUT/study/``.
"""

import json

import numpy as np

from ..analysis import plots


def stage_plots(ctx):
    out = ctx.out / "plots"
    out.mkdir(exist_ok=True)
    written = []

    def save(name, rgba):
        plots.write_png(out / name, rgba)
        written.append(f"plots/{name}")

    syn_path = ctx.data.get("synergies")
    if syn_path:
        syn = json.loads(open(syn_path).read())
        ns = np.arange(1, len(syn["r2"]) + 1)
        save("r2_vaf_vs_n.png", plots.line_plot(
            {"r2": (ns, syn["r2"]), "VAF": (ns, syn["vaf"])}, markers=True, ylim=(0.0, 1.0),
            hlines=(0.9,), title=f"Model order: N = {syn['n_synergies']} ({syn['rule']})",
            xlabel="N synergies", ylabel="r$^2$ / VAF"))
        W = np.asarray(syn["W"])
        save("W_bars.png", plots.bar_plot(
            {f"w{i + 1}": W[:, i] for i in range(W.shape[1])}, syn["muscles"],
            title="Synergy weights W (muscles x N)", ylabel="Weight (unit norm)"))
        series = {}
        for cond in sorted({t["condition"] for t in syn["trials"]}):
            trial = next(t for t in syn["trials"] if t["condition"] == cond)
            C = np.asarray(trial["C"])
            t = np.arange(C.shape[1]) / float(trial["rate"])
            for i in range(C.shape[0]):
                series[f"c{i + 1} {cond}"] = (t, C[i])
        save("coefficients.png", plots.line_plot(
            series, title="Coefficients c$_i$(t), first trial per condition", xlabel="Time (s)",
            ylabel="c$_i$"))
    opt_path = ctx.out / "optimise.json"
    if opt_path.exists():
        opt = json.loads(opt_path.read_text())
        series = {}
        for method in ("keyframes", "stepwise"):
            xc = opt.get(method, {}).get("xcorr")
            if not xc:
                continue
            lags = np.asarray(xc["lags_s"])
            for i, r in enumerate(np.atleast_2d(xc["r"])):
                series[f"c{i + 1} {method}"] = (lags, np.asarray(r))
        if series:
            save("xcorr_original_vs_new.png", plots.line_plot(
                series, title="Cross-correlation of c$_i$ with its optimised curve (Fig 4.15)",
                xlabel="Lag (s; > 0: the new c$_i$ is later)", ylabel="Normalised cross-correlation"))
    ctx.report["plots"] = written
