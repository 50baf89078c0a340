"""One module per ``devlearn`` subcommand: ``add_arguments(parser)`` and ``run(args) -> int``."""
