"""python -m vpp: the command-line interface."""

from vpp.cli import main

raise SystemExit(main())
