"""The command-line front end.

``blender -b [scene.blend] -c synergist <verb> ...`` (registered with
``bpy.utils.register_cli_command``) and ``python -m synergist <verb> ...`` both call
:func:`main`. Each verb is a module of this package with ``HELP``, ``add_arguments(parser)``
and ``run(args) -> int``; it is imported only when used. A verb only parses its arguments,
calls the core (``analysis``, ``sim``, ``demo``; ``addon.blend_inputs`` for ``--blend``)
and prints; to add one, write ``cli/<verb>.py`` and add a line to :data:`VERBS` and ``_HELP``.
Exit code 0 on success; on failure one line on stderr (a traceback only with ``--debug``); a
warning is one line on stderr, ``synergist VERB: warning: FILE: ...``.
"""

import argparse
import importlib
import sys
import warnings

from ..errors import SynergistError

# verb -> module of this package. Keep in the order of the pipeline.
VERBS = {
    "version": "version",
    "demo": "demo",
    "extract": "extract",
    "angles": "angles",
    "simulate": "simulate",
    "adapt": "adapt",
    "optimise": "optimise",
    "motion-synergies": "motion_synergies",
    "direct": "direct",
    "study": "study",
    "batch": "batch",
}

_HELP = {
    "version": "print the Synergist, Blender, MuJoCo, SciPy and NumPy versions",
    "demo": "run the whole pipeline on the embedded demo data and write a .blend and report.json",
    "extract": "extract muscle synergies from C3D/CSV recordings and write synergies.json",
    "angles": "anatomical joint angles of the arm (ISB and throwing conventions) from a C3D's markers",
    "simulate": "simulate the MuJoCo arm driven by synergies; r^2 of joint angles per DoF vs the targets",
    "adapt": "adapt the arm's muscle parameters (F0, l_mr, r, q_r per DoF) to a throw's joint angles",
    "optimise": "re-optimise a throw's synergy coefficients (keyframe method or the thesis's per-step one)",
    "motion-synergies": "synergies from motion alone (inverse dynamics + static optimisation + NMF), no EMG",
    "direct": "direct the throw: re-optimise the c_i keys for a release speed or a target point",
    "study": "multi-subject study (Chapter 3): release features, synergies per condition, common strategy",
    "batch": "run a dataset (files, folders, a study manifest) through a chain of verbs on Dask, resumable",
}


def _verb_module(name):
    return importlib.import_module(f".{VERBS[name]}", __package__)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="synergist",
        description="Synergist: muscle synergies (W muscles x N, C N x time) for Blender characters.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for name in VERBS:
        sub.add_parser(name, help=_HELP.get(name, ""), add_help=False)
    return parser


def main(argv=None):
    """Run one verb; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    if debug:
        argv.remove("--debug")
    parser = build_parser()
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0
    name = argv[0]
    if name not in VERBS:
        print(f"synergist: error: unknown verb {name!r} (choose from {', '.join(VERBS)})",
              file=sys.stderr)
        return 2
    try:
        module = _verb_module(name)
        vparser = argparse.ArgumentParser(prog=f"synergist {name}",
                                          description=getattr(module, "HELP", _HELP.get(name)))
        vparser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
        module.add_arguments(vparser)
        args = vparser.parse_args(argv[1:])
        args.debug = debug
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning(name)
            return int(module.run(args) or 0)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    except KeyboardInterrupt:
        print(f"synergist {name}: cancelled", file=sys.stderr)
        return 130
    except (SynergistError, OSError) as exc:
        if debug:
            raise
        print(f"synergist {name}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except Exception as exc:  # an internal error: still one line unless --debug
        if debug:
            raise
        print(f"synergist {name}: internal error: {type(exc).__name__}: {_one_line(exc)} "
              "(run with --debug for the traceback)", file=sys.stderr)
        return 3


def _one_line_warning(verb):
    """A ``warnings.showwarning`` that prints ``synergist VERB: warning: MESSAGE`` as one line on
    stderr (the message names its file; no source line, no install path)."""

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"synergist {verb}: warning: {' '.join(str(message).split())}", file=file or sys.stderr)

    return show


def _one_line(exc):
    return " ".join(str(exc).split()) or type(exc).__name__


def blender_handler(argv):
    """The handler given to ``bpy.utils.register_cli_command``."""
    return main(list(argv))
