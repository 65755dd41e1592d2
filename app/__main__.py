"""``python -m app``: the same as ``vpp-app``."""

from app.main import main

raise SystemExit(main())
