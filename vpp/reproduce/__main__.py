"""python -m vpp.reproduce docs/summary.json [--readme README.md]: render docs/README_SECTION.md (and the README block)."""

from vpp.reproduce.report import main

raise SystemExit(main())
