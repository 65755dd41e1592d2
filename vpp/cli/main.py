"""The ``vpp`` parser and entry point.

Each subcommand is a module of this package with ``register(subparsers)``, which
adds its parser with :func:`vpp.cli.options.add_command` (binding its ``run``).
To add one, write ``vpp/cli/NAME.py`` and list it in :data:`SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from vpp.cli import figures, pulse, stability, sweep, threshold, wall
from vpp.cli.options import EXIT_USAGE, Parser
from vpp.errors import VppError

SUBCOMMANDS = (pulse, threshold, wall, figures, sweep, stability)
"""The subcommand modules, in the order of ``vpp --help``."""


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="vpp", description="Prescribed performance control with vanishing vector fields (headless experiments)")
    sub = p.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    sub.required = True
    for module in SUBCOMMANDS:
        module.register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.run(args)
        return code
    except VppError as exc:
        sys.stderr.write(f"vpp: error: {exc}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("vpp: interrupted\n")
        return 130
    except BrokenPipeError:  # e.g. `vpp pulse ... | head`
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
