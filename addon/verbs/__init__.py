"""Command-line verbs, one module each: ``HELP``, ``add_arguments(parser)``, ``run(args) -> int``."""
