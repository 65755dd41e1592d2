"""A site plot (lessons.shown.SitePlot) as an SVG file: matplotlib (Agg), text kept as text, no date, a fixed hash salt
(the same run gives the same bytes)."""

from __future__ import annotations

import io

from lessons.shown import SitePlot

SIZE_IN = (5.4, 2.7)
"""Figure size [inch]."""


def svg(plot: SitePlot) -> bytes:
    """The plot drawn on one Axes, with a grid and (if it labels curves) a legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with plt.rc_context({"svg.fonttype": "none", "font.size": 9, "svg.hashsalt": "vpp"}):
        fig, ax = plt.subplots(figsize=SIZE_IN, layout="constrained")
        plot.draw(ax)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
        buf = io.BytesIO()
        fig.savefig(buf, format="svg", metadata={"Date": None})
        plt.close(fig)
    return buf.getvalue()
