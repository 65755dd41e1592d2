"""Headless reproduction of the paper's Section IV (``vpp figures``, ``vpp sweep``).

Modules, in the order the data flows:
  pool         the one process pool (used by the sweep and the figure set); no UI
  progress     tqdm bar on stderr, only onto a terminal
  certificate  the a-posteriori check of Theorem 2 on a simulated run
  sweep        the Fig. 6 sweep: one pulse run per amplitude, the two stiffness clusters
  jobs         FigureOptions and every run of Section IV as a pool job
  measure      run the jobs, reduce them to the typed Summary
  summary      the Summary dataclasses = summary.json, both ways
  claims       one judge per claim of Section IV (JUDGES)
  report       REPRODUCTION.md and the README section, from a stored Summary
  tables       the table behind each figure; the CSV writer
  plots        the matplotlib figures
  figures      make_figures: all of the above into one directory
  __main__     python -m vpp.reproduce SUMMARY [--readme README.md]: the README section
"""

from vpp.reproduce.figures import FILES, make_figures
from vpp.reproduce.jobs import FigureOptions
from vpp.reproduce.summary import Claim, Summary

__all__ = ["FILES", "Claim", "FigureOptions", "Summary", "make_figures"]
