"""Command line: ``vpp pulse | threshold | wall | figures | sweep`` (also ``python -m vpp``).

Each subcommand prints readable text, or exactly one JSON object with --json
(its keys are a contract: they stay as they are). Bad arguments: one line on
stderr naming the problem, exit code 2.

  options    the parser class, validators and the options every subcommand shares
  main       build_parser(), main(); SUBCOMMANDS lists the subcommand modules
  pulse, threshold, wall, figures, sweep   one module per subcommand
"""

from vpp.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
