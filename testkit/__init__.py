"""What the tests and the benchmarks share, not the product: :mod:`testkit.scripted`, a scripted client of the served
page (tabs speaking viser's protocol), the real browser's path and flags, ports, polling and HTTP helpers.

It is not in the wheel (pyproject's ``[tool.setuptools.packages.find]`` leaves it out): the tests import it from the
checkout's root (``python -m pytest`` there; pyproject's ``pythonpath``), the benchmarks add the root to ``sys.path``.
"""
