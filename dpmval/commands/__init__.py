"""Subcommands of the ``dpmval`` CLI: one module each, ``add_args(parser)`` and
``run(args) -> exit code`` (wired in :data:`dpmval.cli.COMMANDS`)."""
