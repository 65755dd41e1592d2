"""vpp.columns is the one table of recorded quantities: the live ring's layout, both CSVs' headers (the page's
export and the reproduction's docs/*.csv) and the page's plot labels are read from it, not from a copy."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.live import record as R
from app.live.session import Session
from app.page.plots import Plots
from vpp import columns as C
from vpp.experiments import WALL_CASES
from vpp.records import Record
from vpp.reproduce import tables as FT
from vpp.tables import read_csv

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def test_a_column_name_carries_its_display_unit() -> None:
    assert C.T.column().csv() == "t_s"
    assert C.E.column("x").csv() == "e_x_mm" and C.E.label == "e [mm]" and C.E.shown(0.002) == pytest.approx(2.0)
    assert C.FC.column("x").csv() == "fc_x_n" and C.U.column("1").csv() == "u1_n_m" and C.X.column("z").csv() == "x_z"
    assert C.FC_NORM.column().csv("vpp") == "fc_norm_vpp_n" and C.RHO.text(0.02) == "20 mm" and C.RHO.to_si(20.0) == 0.02
    with pytest.raises(ValueError, match="same unit"):
        C.Quantity("w", "w", "m", "m", 2.0, (), "a length shown in its own unit, scaled")


def test_the_ring_is_laid_out_by_the_table() -> None:
    """Each quantity of the ring's layout sits where the table's widths put it, and reads back as what was pushed."""
    assert R.LAYOUT == (*C.RECORDED, C.QD, C.S)
    at = 0
    for q in R.LAYOUT:
        assert R.AT[q.name] == slice(at, at + q.width)
        at += q.width
    ring = R.Ring(4)
    rec = Record(
        1.5,
        np.array([0.1, 0.2, 0.3]),
        np.array([1.0, 2.0, 3.0]),
        [0.4, 0.5, 0.6],
        [0.41, 0.52, 0.63],
        0.02,
        [7.0, 8.0, 9.0],
        [-3.0, 2.0, 1.0],
        [4.0, 5.0, 6.0],
        {"pulse": [-3.0, 0.0, 0.0], "drag": [0.0, 2.0, 1.0]},
    )
    ring.push(rec)
    entry, run = ring._rows()[0], ring.run()
    for q in R.LAYOUT:
        assert entry[R.AT[q.name]] == pytest.approx(run.series(q)[0])
    back = ring.last()
    assert back is not None and back.t == rec.t and back.rho == rec.rho and back.p == rec.p and back.s == rec.s
    assert back.q.tolist() == rec.q.tolist() and back.v.tolist() == rec.v.tolist() and back.fc_by_kind == rec.fc_by_kind


def test_the_page_csv_is_the_table_in_display_units(tmp_path: Path) -> None:
    """The page's CSV: the header is the table's, every column the run's SI values times the table's scale."""
    s = Session()
    for _ in range(30):
        s.advance(1 / 30)
    s.push((1.0, 0.0, 0.0), amplitude=40.0)
    for _ in range(15):
        s.advance(1 / 30)
    text = s.csv().decode()
    assert text.splitlines()[0] == f"# {C.units_note()}"
    header = next(line for line in text.splitlines() if not line.startswith("#")).split(",")
    assert header == R.CSV_HEADER == C.csv_header()
    path = tmp_path / "session.csv"
    path.write_text(text, encoding="utf-8")
    table = read_csv(path)
    run = s.ring.run()
    for q in C.CSV_QUANTITIES:
        values = q.show(run.series(q)).reshape(len(run), q.width)
        for j, col in enumerate(q.columns):
            np.testing.assert_allclose(table[col.csv()], values[:, j], rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(table["e_x_mm"])) > 1.0  # a 40 N push: millimetres, not metres


def test_the_reproduction_csvs_are_headed_by_the_table() -> None:
    """docs/*.csv: the time tables' columns are the table's names (the unit in each), as vpp.reproduce.tables makes them."""
    heads = {
        name: (DOCS / f"{name}.csv").read_text(encoding="utf-8").splitlines()[0].split(",") for name in ("fig4", "fig5", "fig7", "funnel")
    }
    for name in ("fig4", "fig5"):
        assert heads[name] == [FT.TIME, *FT.ERRORS, FT.FUNNEL, FT.NEG_FUNNEL, FT.force_column("x")]
        assert heads[name] == ["t_s", "e_x_mm", "e_y_mm", "e_z_mm", "rho_mm", "neg_rho_mm", "fc_x_n"]
    assert heads["fig7"] == [FT.TIME, *(FT.wall_column(w.key) for w in WALL_CASES)]
    assert heads["funnel"] == [FT.TIME, *(FT.funnel_column(a, tag) for tag in ("10n", "40n") for a in C.XYZ)]


class _Gui:
    """What Plots builds into: every uPlot's series and axes, kept."""

    def __init__(self) -> None:
        self.plots: list[dict[str, Any]] = []

    def add_markdown(self, content: str, **_: Any) -> Any:
        return type("Md", (), {"content": content})()

    def add_uplot(self, data: Any, series: Any, **kw: Any) -> Any:
        self.plots.append({"series": [s.get("label") for s in series], **kw})
        return type("Handle", (), {"remove": lambda self: None})()


def test_the_plot_labels_and_axes_are_the_tables() -> None:
    """The x, e and |Fc| plots name their series and axes by vpp.columns (the comparison's series too)."""
    gui = _Gui()
    Plots(gui, twin="stiff impedance")
    x, _, e, f = gui.plots
    xyz = C.XYZ
    assert x["series"][:4] == [C.T.label, *(C.X.column(a).symbol for a in xyz)]
    assert x["series"][6:9] == [f"{C.X.column(a).symbol} (stiff impedance)" for a in xyz]
    assert e["series"][:4] == [C.T.label, *(C.E.column(a).symbol for a in xyz)]
    assert f["series"][1] == C.FC_NORM.symbol
    labels = [tuple(axis.get("label") for axis in p["axes"]) for p in (x, e, f)]
    assert labels == [(C.T.label, C.X.label), (C.T.label, C.E.label), (C.T.label, C.FC_NORM.label)]
    assert C.E.unit in e["title"]


def test_app_writes_no_unit_conversion_of_its_own() -> None:
    """No hand-written mm conversion in app/: every scale to a display unit is vpp.columns'."""
    found = [
        f"{path.relative_to(ROOT)}:{n}"
        for path in sorted((ROOT / "app").rglob("*.py"))
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if re.search(r"[*/]\s*1e3\b|\b1e3\s*[*/]|[*/]\s*1000(\.0)?\b|\b1000(\.0)?\s*[*/]|[*/]\s*1e-3\b", line)
    ]
    assert found == []
