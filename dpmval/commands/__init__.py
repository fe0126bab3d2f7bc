"""Subcommands of the ``dpmval`` CLI; each module defines ``register(subparsers)``."""
