"""`vpp figures` / `vpp sweep` (issue #4): a reduced figure set end to end, CSV = plotted data,
REPRODUCTION.md rows = summary.json claims, parallel sweep = serial sweep.

The reduced set (4 sweep amplitudes, thresholds to 1 N, the fast-rate runs at
2 kHz instead of 10 kHz) takes a few seconds; the full set is benchmarks/figures.py.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vpp.cli import main
from vpp.reproduce import FILES, Summary, plots, progress
from vpp.reproduce import claims as claims_module
from vpp.reproduce.claims import claims
from vpp.reproduce.report import readme_section, reproduction_markdown, splice_readme, table_rows
from vpp.reproduce.sweep import sweep
from vpp.tables import read_csv

REDUCED = ["--amplitudes", "4", "--wall-rate", "2000", "--threshold-tol", "1", "--json"]
DOCS = Path(__file__).resolve().parent.parent / "docs"


@pytest.fixture(scope="module")
def reduced(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Run `vpp figures` (reduced) through the CLI, keeping every Figure it saves."""
    out = tmp_path_factory.mktemp("figs")
    saved: dict[str, Any] = {}
    real_save = plots.save

    def keep(fig: Any, path: Path) -> None:
        fig.savefig(path, dpi=40)
        saved[Path(path).name] = fig

    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        mp.setattr(plots, "save", keep)
        rc = main(["figures", "--out", str(out), *REDUCED])
    assert plots.save is real_save
    return {"rc": rc, "out": out, "stdout": stdout.getvalue(), "stderr": stderr.getvalue(), "figures": saved}


@pytest.mark.slow
def test_reduced_set_writes_every_file(reduced: dict[str, Any]) -> None:
    """Every file of the issue's list exists and is non-empty; PNGs are PNGs."""
    assert reduced["rc"] == 0
    for name in FILES:
        path = reduced["out"] / name
        assert path.is_file() and path.stat().st_size > 0, name
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(reduced["figures"]) == {n for n in FILES if n.endswith(".png")}


@pytest.mark.slow
def test_json_is_one_object_and_stderr_has_no_progress(reduced: dict[str, Any]) -> None:
    """--json: exactly one JSON object on stdout; no progress bar when stderr is not a terminal."""
    data = json.loads(reduced["stdout"])
    assert set(data) == {"out", "files", "claims", "passed", "total", "wall_s", "compute_wall_s"}
    assert all(set(c) == {"id", "claim", "paper", "measured", "criterion", "pass"} for c in data["claims"])
    assert data["files"] == list(FILES)
    assert data["total"] == len(data["claims"]) == 8
    assert reduced["stderr"] == ""


@pytest.mark.slow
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


@pytest.mark.slow
def test_fig6_csv_is_the_sweep(reduced: dict[str, Any]) -> None:
    """fig6.csv holds the sweep of summary.json: same amplitudes, stiffness and modes."""
    s = json.loads((reduced["out"] / "summary.json").read_text(encoding="utf-8"))
    t = read_csv(reduced["out"] / "fig6.csv")
    assert len(s["sweep"]["amplitudes_n"]) == 4
    np.testing.assert_allclose(t["amplitude_n"], s["sweep"]["amplitudes_n"], rtol=1e-9)
    np.testing.assert_allclose(t["stiffness_n_per_m"], s["sweep"]["stiffness_n_per_m"], rtol=1e-9)
    assert [bool(v) for v in t["nominal"]] == [m == "nominal" for m in s["sweep"]["mode"]]


def _summary(path: Path) -> Summary:
    return Summary.from_json(json.loads(path.read_text(encoding="utf-8")))


@pytest.mark.slow
def test_summary_json_round_trips_through_the_typed_summary(reduced: dict[str, Any]) -> None:
    """summary.json -> Summary -> JSON gives back the same object, key order included."""
    raw = json.loads((reduced["out"] / "summary.json").read_text(encoding="utf-8"))
    again = Summary.from_json(raw).to_json()
    assert again == raw and list(again) == list(raw)
    assert json.dumps(again, indent=2, ensure_ascii=False) == json.dumps(raw, indent=2, ensure_ascii=False)


@pytest.mark.slow
def test_reproduction_rows_come_from_summary(reduced: dict[str, Any]) -> None:
    """REPRODUCTION.md is the rendering of summary.json: its table rows are the stored claims, and the
    claims are recomputed identically from the stored numbers."""
    s = _summary(reduced["out"] / "summary.json")
    md = (reduced["out"] / "REPRODUCTION.md").read_text(encoding="utf-8")
    assert md == reproduction_markdown(s)
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and ln[2].isdigit()]
    assert s.claims is not None
    assert rows == table_rows(s)
    assert len(rows) == len(s.claims)
    for row, claim in zip(rows, s.claims, strict=True):
        assert claim.measured.replace("|", "\\|") in row
        assert row.rstrip().endswith("| pass |" if claim.passed else "| **FAIL** |")
    assert claims(dataclasses.replace(s, claims=None)) == s.claims
    # a changed number in summary.json changes the rendered row
    s = dataclasses.replace(s, threshold=dataclasses.replace(s.threshold, threshold_n=3.0))
    s = dataclasses.replace(s, claims=claims(s))
    assert "3.00 N at" in reproduction_markdown(s)
    assert not next(c for c in s.claims if c.id == "threshold_12n").passed


def _set(obj: Any, path: str, value: Any) -> Any:
    """``obj`` with the field at dotted ``path`` replaced (frozen dataclasses; dict keys by name)."""
    head, _, rest = path.partition(".")
    if isinstance(obj, dict):
        return {**obj, head: _set(obj[head], rest, value) if rest else value}
    return dataclasses.replace(obj, **{head: _set(getattr(obj, head), rest, value) if rest else value})


FALSIFIED = [
    ("pulse_10n_nominal", {"pulse_10n.nominal": False}),
    ("pulse_40n_leaves_returns", {"pulse_40n.nominal": True}),
    ("pulse_40n_leaves_returns", {"pulse_40n.back_to_nominal_s": None}),
    ("two_stiffness_clusters", {"sweep.clusters.ratio_min_nominal_to_max_contact": 5.0}),
    ("two_stiffness_clusters", {"sweep.clusters.ratio_min_nominal_to_max_contact": None}),
    ("threshold_12n", {"threshold.threshold_n": 20.0}),
    ("threshold_tunable_by_k", {"threshold_k2.threshold_n": 10.6}),
    ("theorem2_force_level", {"theorem1.proven_n": 12.0}),
    ("theorem2_force_level", {"theorem1.proven_k2_n": 30.0}),
    ("theorem2_force_level", {"theorem1.a_posteriori.certified_runs_nominal": 0}),
    ("theorem2_force_level", {"theorem1.a_posteriori.level_n": 11.0}),
    ("wall_lowest_force", {"wall.controllers.vpp.peak_force_n": 200.0}),
    ("free_motion_tracking", {"free_motion.vpp.max_abs_error_after_transient_m": 1e-4}),
]


@pytest.mark.slow
@pytest.mark.parametrize("cid, changes", FALSIFIED, ids=[f"{c}-{next(iter(ch))}" for c, ch in FALSIFIED])
def test_each_judge_fails_when_its_claim_is_false(reduced: dict[str, Any], cid: str, changes: dict[str, Any]) -> None:
    """Each judge passes on the measured summary and fails on the same summary with the claim made false."""
    s = _summary(reduced["out"] / "summary.json")
    judge = getattr(claims_module, cid)
    assert judge(s).passed and judge(s).id == cid
    for path, value in changes.items():
        s = _set(s, path, value)
    assert not judge(s).passed


@pytest.mark.slow
def test_force_level_estimate_is_reported_not_judged(reduced: dict[str, Any]) -> None:
    """Claim 6 keeps the three levels apart: an estimate above the measured threshold does not change the verdict,
    and the row quotes the proven, estimated and measured numbers of the summary."""
    s = _summary(reduced["out"] / "summary.json")
    t = s.theorem1
    row = claims_module.theorem2_force_level(_set(s, "theorem1.estimate_n", 50.0))
    assert row.passed
    text = claims_module.theorem2_force_level(s).measured
    assert f"proven {t.proven_n:.2f} N" in text and f"estimated {t.estimate_n:.2f} N" in text
    assert f"measured {s.threshold.threshold_n:.2f} N" in text
    assert t.proven_n < t.a_posteriori.level_n <= s.threshold.threshold_n  # type: ignore[operator]
    assert t.a_posteriori.pulse_10n_certified and not t.a_posteriori.pulse_40n_certified


@pytest.mark.slow
def test_reduced_claims_that_do_not_depend_on_the_reduction(reduced: dict[str, Any]) -> None:
    """Fig. 4/5/6/7 claims hold on the reduced set too (10 N nominal, 40 N out and back, two clusters, VPP lowest force)."""
    s = _summary(reduced["out"] / "summary.json")
    by_id = {c.id: c for c in s.claims or ()}
    for cid in ("pulse_10n_nominal", "pulse_40n_leaves_returns", "two_stiffness_clusters", "theorem2_force_level", "wall_lowest_force"):
        assert by_id[cid].passed, by_id[cid]
    assert s.setup.wall_control_rate_hz == 2000
    assert s.wall_base_rate.stiff_stability_ratio is not None and s.wall_base_rate.stiff_stability_ratio > 2.0  # stiff impedance, 1 kHz
    assert s.pulse_10n.d0.inside_d0
    assert not s.pulse_40n.d0.exists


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
    assert set(d) == {"axis", "amplitudes_n", "stiffness_n_per_m", "mode", "max_abs_x", "workers", "wall_s", "clusters"}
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
    """tqdm on the given stream only when enabled; never onto a non-terminal or under --json / --no-progress."""
    off, on = io.StringIO(), io.StringIO()
    with progress.bar(3, "x", enabled=False, stream=off) as bar:
        for i in range(3):
            progress.on_done(bar, ["a", "b", "c"])(i)
    assert off.getvalue() == ""
    threads = threading.active_count()
    with progress.bar(2, "job", enabled=True, stream=on) as bar:
        assert threading.active_count() == threads  # no tqdm monitor thread: the pool can still fork
        done = progress.on_done(bar, ["a", "b"])
        done(0)
        done(1)
    assert "job" in on.getvalue() and "2/2" in on.getvalue()

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    assert progress.wanted(stream=Tty())
    assert not progress.wanted(json_output=True, stream=Tty())
    assert not progress.wanted(no_progress=True, stream=Tty())
    assert not progress.wanted(stream=io.StringIO())


@pytest.mark.skipif(not (DOCS / "summary.json").is_file(), reason="docs/ not generated")
def test_committed_docs_are_the_rendering_of_committed_summary() -> None:
    """docs/REPRODUCTION.md and docs/README_SECTION.md are exactly what docs/summary.json renders to
    (nobody edited the table by hand); the committed set is the full one (>= 30 amplitudes, Fig. 7 at 10 kHz)."""
    s = _summary(DOCS / "summary.json")
    assert (DOCS / "REPRODUCTION.md").read_text(encoding="utf-8") == reproduction_markdown(s)
    assert (DOCS / "README_SECTION.md").read_text(encoding="utf-8") == readme_section(s) + "\n"
    assert claims(dataclasses.replace(s, claims=None)) == s.claims
    assert s.setup.n_amplitudes >= 30 and s.setup.wall_control_rate_hz == 10000
    readme = (DOCS.parent / "README.md").read_text(encoding="utf-8")
    assert splice_readme(readme, readme_section(s)) == readme
