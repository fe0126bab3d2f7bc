"""The ``dpmval`` command line: ``main(argv=None) -> int``, testable in-process.

Each subcommand lives in its own module under :mod:`dpmval.commands` and exposes
``register(subparsers)``; that function adds its parser and sets ``func`` (taking the
parsed namespace and returning an exit code). Modules are discovered automatically.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
from collections.abc import Sequence

from dpmval import __version__
from dpmval.errors import CheckFailed, DpmvalError, HarnessError, ParameterError
from dpmval.executors.base import Pending

EXIT_OK, EXIT_CHECK_FAILED, EXIT_HARNESS, EXIT_USAGE = 0, 1, 3, 2


def build_parser() -> argparse.ArgumentParser:
    import dpmval.commands as commands

    parser = argparse.ArgumentParser(
        prog="dpmval", description="Validate OpenFOAM's DPMFoam against Fernandes et al. 2018")
    parser.add_argument("--version", action="version", version=f"dpmval {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"dpmval.commands.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        datefmt="%H:%M:%S")
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except ParameterError as exc:
        print(f"dpmval: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Pending as exc:  # --no-wait on a cluster: not an error, results come later
        print(f"dpmval: {exc}", file=sys.stderr)
        return EXIT_OK
    except CheckFailed as exc:
        print(f"dpmval: check failed: {exc}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    except HarnessError as exc:
        print(f"dpmval: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_HARNESS
    except DpmvalError as exc:  # pragma: no cover - every error is one of the above
        print(f"dpmval: {exc}", file=sys.stderr)
        return EXIT_HARNESS
    except KeyboardInterrupt:
        print("dpmval: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
