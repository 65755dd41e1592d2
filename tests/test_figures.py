"""`vpp figures` / `vpp sweep` (issue #4): a reduced figure set end to end, CSV = plotted data,
REPRODUCTION.md rows = summary.json claims, parallel sweep = serial sweep.

The reduced set (4 sweep amplitudes, thresholds to 1 N, the fast-rate runs at
2 kHz instead of 10 kHz) takes a few seconds; the full set is benchmarks/figures.py.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vpp import figures_plot
from vpp.cli import main
from vpp.figures import FILES
from vpp.figures_claims import claims, readme_section, reproduction_markdown, table_rows
from vpp.figures_plot import read_csv
from vpp.figures_progress import Progress
from vpp.sweep import sweep

REDUCED = ["--amplitudes", "4", "--wall-rate", "2000", "--threshold-tol", "1", "--json"]
DOCS = Path(__file__).resolve().parent.parent / "docs"


@pytest.fixture(scope="module")
def reduced(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Run `vpp figures` (reduced) through the CLI, keeping every Figure it saves."""
    out = tmp_path_factory.mktemp("figs")
    saved: dict[str, Any] = {}
    real_save = figures_plot.save

    def keep(fig: Any, path: Path) -> None:
        fig.savefig(path, dpi=40)
        saved[Path(path).name] = fig

    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        mp.setattr(figures_plot, "save", keep)
        rc = main(["figures", "--out", str(out), *REDUCED])
    assert figures_plot.save is real_save
    return {"rc": rc, "out": out, "stdout": stdout.getvalue(), "stderr": stderr.getvalue(), "figures": saved}


def test_reduced_set_writes_every_file(reduced: dict[str, Any]) -> None:
    """Every file of the issue's list exists and is non-empty; PNGs are PNGs."""
    assert reduced["rc"] == 0
    for name in FILES:
        path = reduced["out"] / name
        assert path.is_file() and path.stat().st_size > 0, name
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(reduced["figures"]) == {n for n in FILES if n.endswith(".png")}


def test_json_is_one_object_and_stderr_has_no_progress(reduced: dict[str, Any]) -> None:
    """--json: exactly one JSON object on stdout; no progress bar when stderr is not a terminal."""
    data = json.loads(reduced["stdout"])
    assert data["files"] == list(FILES)
    assert data["total"] == len(data["claims"]) == 8
    assert reduced["stderr"] == ""


def test_csv_columns_match_plotted_data(reduced: dict[str, Any]) -> None:
    """Each data curve of each PNG is, point for point, two columns of the CSV named in its gid."""
    checked = 0
    for png, fig in reduced["figures"].items():
        curves = [ln for ax in fig.axes for ln in ax.get_lines() if (ln.get_gid() or "").count(":") == 2]
        assert curves, f"{png} has no data curve"
        for line in curves:
            csv_name, xcol, ycol = line.get_gid().split(":")
            assert csv_name == png.replace(".png", ".csv")
            table = read_csv(reduced["out"] / csv_name)
            xd, yd = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
            np.testing.assert_allclose(xd, table[xcol], rtol=1e-9, atol=1e-300)
            np.testing.assert_allclose(yd, table[ycol], rtol=1e-9, atol=1e-300, equal_nan=True)
            checked += 1
    assert checked >= 20


def test_fig6_csv_is_the_sweep(reduced: dict[str, Any]) -> None:
    """fig6.csv holds the sweep of summary.json: same amplitudes, stiffness and modes."""
    s = json.loads((reduced["out"] / "summary.json").read_text(encoding="utf-8"))
    t = read_csv(reduced["out"] / "fig6.csv")
    assert len(s["sweep"]["amplitudes_n"]) == 4
    np.testing.assert_allclose(t["amplitude_n"], s["sweep"]["amplitudes_n"], rtol=1e-9)
    np.testing.assert_allclose(t["stiffness_n_per_m"], s["sweep"]["stiffness_n_per_m"], rtol=1e-9)
    assert [bool(v) for v in t["nominal"]] == [m == "nominal" for m in s["sweep"]["mode"]]


def test_reproduction_rows_come_from_summary(reduced: dict[str, Any]) -> None:
    """REPRODUCTION.md is the rendering of summary.json: its table rows are the stored claims, and the
    claims are recomputed identically from the stored numbers."""
    s = json.loads((reduced["out"] / "summary.json").read_text(encoding="utf-8"))
    md = (reduced["out"] / "REPRODUCTION.md").read_text(encoding="utf-8")
    assert md == reproduction_markdown(s)
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and ln[2].isdigit()]
    assert rows == table_rows(s)
    assert len(rows) == len(s["claims"])
    for row, claim in zip(rows, s["claims"], strict=True):
        assert claim["measured"].replace("|", "\\|") in row
        assert row.rstrip().endswith("| pass |" if claim["pass"] else "| **FAIL** |")
    assert claims({k: v for k, v in s.items() if k != "claims"}) == s["claims"]
    # a changed number in summary.json changes the rendered row
    s["threshold"]["threshold_n"] = 3.0
    s["claims"] = claims(s)
    assert "3.00 N at" in reproduction_markdown(s)
    assert not next(c for c in s["claims"] if c["id"] == "threshold_12n")["pass"]


def test_reduced_claims_that_do_not_depend_on_the_reduction(reduced: dict[str, Any]) -> None:
    """Fig. 4/5/6/7 claims hold on the reduced set too (10 N nominal, 40 N out and back, two clusters, VPP lowest force)."""
    s = json.loads((reduced["out"] / "summary.json").read_text(encoding="utf-8"))
    by_id = {c["id"]: c for c in s["claims"]}
    for cid in ("pulse_10n_nominal", "pulse_40n_leaves_returns", "two_stiffness_clusters", "wall_lowest_force"):
        assert by_id[cid]["pass"], by_id[cid]
    assert s["setup"]["wall_control_rate_hz"] == 2000
    assert s["wall_base_rate"]["stiff_stability_ratio"] > 2.0  # the 1 kHz note: stiff impedance unstable at 1 kHz ZOH
    assert s["pulse_10n"]["invariant_set"]["inside_d0"]
    assert not s["pulse_40n"]["invariant_set"]["exists"]


def test_parallel_sweep_equals_serial() -> None:
    """Two worker processes give exactly the numbers of one in-process serial sweep."""
    amps = [5.0, 11.0, 40.0]
    serial = sweep(amps, workers=1)
    parallel = sweep(amps, workers=2)
    assert parallel.points == serial.points
    assert parallel.modes == ["nominal", "contact_reaction", "contact_reaction"]


def test_sweep_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    """`vpp sweep --json`: amplitudes, stiffness and mode per amplitude, nothing on stderr."""
    assert main(["sweep", "--amplitudes", "3", "--min", "5", "--max", "40", "--json"]) == 0
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert d["amplitudes_n"] == [5.0, 22.5, 40.0]
    assert d["mode"] == ["nominal", "contact_reaction", "contact_reaction"]
    assert all(math.isfinite(k) and k > 0 for k in d["stiffness_n_per_m"])
    assert d["stiffness_n_per_m"][0] > 10 * d["stiffness_n_per_m"][2]
    assert err == ""


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep", "--amplitudes", "0"],
        ["sweep", "--min", "5", "--max", "2"],
        ["sweep", "--workers", "0"],
        ["figures"],
        ["figures", "--out", "x", "--wall-rate", "1e6"],
        ["figures", "--out", "x", "--amplitudes", "1"],
    ],
)
def test_bad_arguments_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """Bad arguments: exit code 2 and one line on stderr, nothing on stdout."""
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse errors
        rc = exc.code
    assert rc == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith("vpp: error:") and err.count("\n") == 1


def test_progress_bar_draws_only_when_enabled() -> None:
    """The bar writes to its stream only when enabled, and finishes its line."""
    off, on = io.StringIO(), io.StringIO()
    with Progress(3, "x", stream=off) as bar:  # StringIO is not a TTY: off
        bar.advance(3)
    assert off.getvalue() == ""
    with Progress(2, "job", enabled=True, stream=on, min_interval=0.0) as bar:
        bar.advance(1, "a")
        bar.advance(1, "b")
    text = on.getvalue()
    assert text.startswith("\rjob [") and "2/2" in text and text.endswith("\n")


@pytest.mark.skipif(not (DOCS / "summary.json").is_file(), reason="docs/ not generated")
def test_committed_docs_are_the_rendering_of_committed_summary() -> None:
    """docs/REPRODUCTION.md and docs/README_SECTION.md are exactly what docs/summary.json renders to
    (nobody edited the table by hand); the committed set is the full one (>= 30 amplitudes, Fig. 7 at 10 kHz)."""
    s = json.loads((DOCS / "summary.json").read_text(encoding="utf-8"))
    assert (DOCS / "REPRODUCTION.md").read_text(encoding="utf-8") == reproduction_markdown(s)
    assert (DOCS / "README_SECTION.md").read_text(encoding="utf-8") == readme_section(s)
    assert claims({k: v for k, v in s.items() if k != "claims"}) == s["claims"]
    assert s["setup"]["n_amplitudes"] >= 30 and s["setup"]["wall_control_rate_hz"] == 10000
