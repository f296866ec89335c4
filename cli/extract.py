"""``synergist extract``: recordings -> envelopes -> synergies.json (headless, bpy-free).

Writes DIR/synergies.json: muscles, n_synergies, W (muscles x N), r2 and vaf curves over
N = 1..n_max, rule, settings (the EMG chain and NMF as applied), trials (name, condition, rate,
C), seconds, seed. The work is ``workflows.extract_files.extract_files``.
"""

import re

from .. import defaults
from ..workflows.extract_files import extract_files
from ..errors import SynergistError

HELP = "extract muscle synergies from C3D/CSV recordings and write synergies.json"

_REGEX_CHARS = re.compile(r"[\^$*+?()\[\]{}|\\]")


def add_arguments(parser):
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="C3D or CSV files, one trial each")
    parser.add_argument("--channels", default=None,
                        help="comma-separated channel labels, or a regular expression (default: the "
                        "channels that look like EMG by label, description and unit)")
    parser.add_argument("--muscles", default=None,
                        help="comma-separated muscle names to map the channels to (e.g. DeltA,Bic)")
    parser.add_argument("--condition", default=None,
                        help="condition label of every input (default: a token like 2m in each name)")
    parser.add_argument("--subject", default=None, help="subject id of every input")
    parser.add_argument("--processed", action="store_true",
                        help="inputs are envelopes already: skip demean, filters and rectification")
    parser.add_argument("--n", default="auto", help="number of synergies: auto (by --rule) or K")
    parser.add_argument("--n-max", type=int, default=None,
                        help=f"largest N of the sweep (default: muscles, at most {defaults.EXTRACT['n_max']})")
    parser.add_argument("--rule", default="slope", choices=["slope", "vaf", "mse"],
                        help="model-order rule for --n auto (default slope)")
    parser.add_argument("--threshold", type=float, default=None,
                        help="VAF threshold (rule vaf, default 0.9) or MSE threshold (rule mse, default 1e-4)")
    parser.add_argument("--restarts", type=int, default=defaults.EXTRACT["restarts"],
                        help=f"NMF restarts (default {defaults.EXTRACT['restarts']})")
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
    path, res = extract_files(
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
