"""``synergist extract``: recordings -> envelopes -> synergies.json (headless, bpy-free).

Writes DIR/synergies.json: muscles, n_synergies, W (muscles x N), r2 and vaf curves over
N = 1..n_max, rule, settings (the EMG chain and NMF as applied), trials (name, condition, rate,
C), seconds, seed. Also the demo stage :func:`demo_stage`.
"""

import json
import re
import warnings
from pathlib import Path

from ...errors import SynergistError

HELP = "extract muscle synergies from C3D/CSV recordings and write synergies.json"

_REGEX_CHARS = re.compile(r"[\^$*+?()\[\]{}|\\]")


def add_arguments(parser):
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="C3D or CSV files, one trial each")
    parser.add_argument("--channels", default=None,
                        help="comma-separated channel labels, or a regular expression")
    parser.add_argument("--muscles", default=None,
                        help="comma-separated muscle names to map the channels to (e.g. DeltA,Bic)")
    parser.add_argument("--condition", default=None,
                        help="condition label of every input (default: a token like 2m in each name)")
    parser.add_argument("--subject", default=None, help="subject id of every input")
    parser.add_argument("--processed", action="store_true",
                        help="inputs are envelopes already: skip demean, filters and rectification")
    parser.add_argument("--n", default="auto", help="number of synergies: auto (by --rule) or K")
    parser.add_argument("--n-max", type=int, default=None, help="largest N of the sweep (default: muscles, at most 10)")
    parser.add_argument("--rule", default="slope", choices=["slope", "vaf", "mse"],
                        help="model-order rule for --n auto (default slope)")
    parser.add_argument("--threshold", type=float, default=None,
                        help="VAF threshold (rule vaf, default 0.9) or MSE threshold (rule mse, default 1e-4)")
    parser.add_argument("--restarts", type=int, default=20, help="NMF restarts (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="NMF seed (default 0)")
    parser.add_argument("--rate", type=float, default=100.0, help="envelope rate in Hz (default 100)")
    parser.add_argument("--time-samples", type=int, default=None,
                        help="time-normalise each trial to K samples")
    parser.add_argument("--normalise", default="peak", choices=["peak", "none"],
                        help="amplitude normalisation (default peak per muscle per subject)")
    parser.add_argument("--window", default=None, help="START:STOP seconds of every trial")
    parser.add_argument("--events", default=None, help="START,STOP event labels bounding every trial")
    parser.add_argument("--out", default="out/extract", help="output folder (default out/extract)")


def parse_channels(text):
    """A regex string when ``text`` has regex characters, else a list of labels split on commas."""
    if text is None:
        return None
    if _REGEX_CHARS.search(text):
        return text
    return [t.strip() for t in text.split(",") if t.strip()]


def _window(text):
    if text is None:
        return None
    try:
        a, b = text.split(":")
        return float(a), float(b)
    except ValueError:
        raise SynergistError(f"--window {text!r}: expected START:STOP in seconds") from None


def run_extract(inputs, out, *, channels=None, muscles=None, condition=None, subject=None,
                processed=False, n="auto", n_max=None, rule="slope", threshold=None, restarts=20,
                seed=0, rate=100.0, time_samples=None, normalise="peak", window=None, events=None,
                log=print):
    """The verb's work as a function; returns (path of synergies.json, Extraction)."""
    from ...analysis import emg, pipeline

    if restarts < 1:
        raise SynergistError(f"--restarts {restarts}: must be at least 1")
    for p in inputs:
        if not Path(p).is_file():
            raise SynergistError(f"{p}: no such file")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trials, excluded = pipeline.load_trials(
            [str(p) for p in inputs], channels=channels, muscles=muscles, condition=condition,
            subject=subject, window=window, events=events)
        settings = emg.Settings(processed=processed, rate_hz=rate, time_samples=time_samples,
                                normalise=None if normalise in (None, "none") else normalise)
        res = pipeline.extract(trials, settings, n=n, rule=rule, n_max=n_max, restarts=restarts,
                               seed=seed, threshold=threshold, excluded=excluded)
    notes = sorted({str(w.message) for w in caught})
    for msg in notes:
        log(f"warning: {msg}")
    data = res.to_json()
    data["warnings"] = notes
    data["inputs"] = [str(p) for p in inputs]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "synergies.json"
    path.write_text(json.dumps(data, indent=1))
    return path, res


def run(args):
    n = args.n
    if n != "auto":
        try:
            n = int(n)
        except ValueError:
            raise SynergistError(f"--n {args.n!r}: give auto or a whole number") from None
    events = None
    if args.events:
        parts = [p.strip() for p in args.events.split(",")]
        if len(parts) != 2:
            raise SynergistError(f"--events {args.events!r}: expected START,STOP event labels")
        events = tuple(parts)
    muscles = [m.strip() for m in args.muscles.split(",") if m.strip()] if args.muscles else None
    path, res = run_extract(
        args.inputs, args.out, channels=parse_channels(args.channels), muscles=muscles,
        condition=args.condition, subject=args.subject, processed=args.processed, n=n,
        n_max=args.n_max, rule=args.rule, threshold=args.threshold, restarts=args.restarts,
        seed=args.seed, rate=args.rate, time_samples=args.time_samples, normalise=args.normalise,
        window=_window(args.window), events=events,
        log=lambda m: print(f"synergist extract: {m}"))
    r2 = res.r2[res.n - 1]
    print(f"{len(res.trials)} trials, {len(res.muscles)} muscles ({', '.join(res.muscles)}): "
          f"N = {res.n} by rule {res.rule}, r2 = {r2:.4f}, VAF = {res.vaf[res.n - 1]:.4f}, "
          f"{res.seconds:.2f} s -> {path}")
    return 0


def match_synergies(W_ref, W):
    """Cosine of each reference synergy (column) to its optimally assigned recovered one.

    Returns (cosines per reference column, index of the matched column in W).
    """
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    a = np.asarray(W_ref, dtype=float)
    b = np.asarray(W, dtype=float)
    a = a / np.linalg.norm(a, axis=0, keepdims=True)
    b = b / np.linalg.norm(b, axis=0, keepdims=True)
    cos = a.T @ b
    rows, cols = linear_sum_assignment(-cos)
    out = np.full(a.shape[1], np.nan)
    idx = np.full(a.shape[1], -1)
    out[rows], idx[rows] = cos[rows, cols], cols
    return out, idx


def demo_stage(ctx):
    """Extract synergies from the demo C3D files; report the recovery of the planted ones.

    The envelopes are peak-normalised per muscle, so the planted W is compared after the same
    per-muscle scaling (1 / the planted envelopes' peak, columns renormalised).
    """
    import numpy as np

    dataset = Path(ctx.data["dataset"])
    truth = ctx.data.get("truth")
    if truth is None:
        from ...analysis import demo_data

        truth = demo_data.load_truth(dataset / "ground_truth.json")
    files = [dataset / t["file"] for t in truth["trials"]]
    out = ctx.out / "extract"
    path, res = run_extract(files, out, muscles=list(truth["muscles"]), seed=ctx.seed,
                            subject=truth.get("subject", {}).get("id"), log=ctx.log)
    W_true = np.asarray(truth["W"])
    peaks = np.max([(W_true @ np.asarray(t["C"])).max(axis=1) for t in truth["trials"]], axis=0)
    W_ref = W_true / peaks[:, None]
    cos, idx = match_synergies(W_ref, res.W)
    ctx.data["synergies"] = path
    ctx.report["extract"] = {
        "synergies_json": str(path), "n_synergies": res.n, "rule": res.rule,
        "muscles": res.muscles, "r2": [round(x, 6) for x in res.r2],
        "vaf": [round(x, 6) for x in res.vaf], "r2_at_n": round(res.r2[res.n - 1], 6),
        "cosine_to_planted": [round(float(c), 6) for c in cos],
        "matched_synergy": [int(i) for i in idx], "seconds": round(res.seconds, 3),
        "seed": ctx.seed, "warnings": res.warnings,
    }
    ctx.log(f"extract: N = {res.n}, r2 = {res.r2[res.n - 1]:.4f}, cosine to planted "
            f"{', '.join(f'{c:.4f}' for c in cos)}")
