"""The `vpp` command line: JSON contracts (keys are stable), readable text, bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from vpp.cli import main

PULSE_KEYS = {"max_abs_x", "max_abs_error_m", "apparent_stiffness_n_per_m", "nominal", "back_to_nominal_s", "steps", "wall_s"}


def _json(capsys, argv: list[str]) -> dict:  # type: ignore[no-untyped-def]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # exactly one JSON object on stdout
    return json.loads(out)


def test_pulse_json_contract(capsys) -> None:  # type: ignore[no-untyped-def]
    d = _json(capsys, ["pulse", "--amplitude", "40", "--json"])
    assert set(d) == PULSE_KEYS
    assert len(d["max_abs_x"]) == 3 and len(d["max_abs_error_m"]) == 3
    assert d["nominal"] is False and d["back_to_nominal_s"] > 0
    assert d["steps"] == 3000
    assert d["apparent_stiffness_n_per_m"] == pytest.approx(40.0 / d["max_abs_error_m"][0])


def test_pulse_nominal_and_options(capsys) -> None:  # type: ignore[no-untyped-def]
    d = _json(capsys, ["pulse", "--amplitude", "10", "--axis", "y", "--k", "0.5", "--ks", "4", "--kv", "30", "--json"])
    assert d["nominal"] is True and d["back_to_nominal_s"] is None
    d = _json(capsys, ["pulse", "--amplitude", "5", "--robot", "ur5", "--json"])
    assert set(d) == PULSE_KEYS


def test_threshold_json_contract(capsys) -> None:  # type: ignore[no-untyped-def]
    d = _json(capsys, ["threshold", "--json"])
    assert set(d) == {"threshold_n", "bracket_n"}
    lo, hi = d["bracket_n"]
    assert d["threshold_n"] == lo and 0 < hi - lo <= 0.05


def test_wall_json_contract(capsys) -> None:  # type: ignore[no-untyped-def]
    d = _json(capsys, ["wall", "--controller", "switched", "--delay", "0.001", "--json"])
    assert set(d) == {"peak_force_n", "max_abs_error_m", "final_error_m"}
    assert d["peak_force_n"] > 0


def test_text_output_is_readable(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["pulse", "--amplitude", "10"]) == 0
    out = capsys.readouterr().out
    assert "apparent stiffness" in out and "nominal throughout" in out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["pulse"], "--amplitude"),
        (["pulse", "--amplitude", "abc"], "not a number"),
        (["pulse", "--amplitude", "nan"], "must be finite"),
        (["pulse", "--amplitude", "10", "--k", "-1"], "k must be > 0"),
        (["pulse", "--amplitude", "10", "--rho0", "0.001", "--rho-inf", "0.01"], "rho_inf must be smaller"),
        (["pulse", "--amplitude", "10", "--robot", "nao"], "invalid choice"),
        (["pulse", "--amplitude", "10", "--axis", "w"], "invalid choice"),
        (["wall", "--controller", "vpp", "--delay", "0.1"], "--delay applies only"),
        (["wall", "--controller", "switched", "--delay", "-1"], ">= 0"),
        (["nosuch"], "invalid choice"),
    ],
)
def test_bad_arguments_one_line_exit_2(argv: list[str], needle: str) -> None:
    """One line on stderr naming the problem, exit code 2, no traceback."""
    p = subprocess.run([sys.executable, "-m", "vpp", *argv], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert needle in lines[0] and "Traceback" not in p.stderr
    assert p.stdout == ""


def test_readme_shows_the_generated_reproduction_section() -> None:
    """The README's figures block is docs/README_SECTION.md verbatim (generated from docs/summary.json)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text(encoding="utf-8")
    start, end = readme.index("<!-- figures:start"), readme.index("<!-- figures:end -->")
    block = readme[readme.index("\n", start) + 1 : end].strip()
    assert block == (root / "docs" / "README_SECTION.md").read_text(encoding="utf-8").strip()


def test_sampling_limit_warnings() -> None:
    """k = 0.8 at 1 kHz sits at the VPP loop's sampled-data limit; the stiff impedance is past its own."""
    p = subprocess.run([sys.executable, "-m", "vpp", "pulse", "--amplitude", "1", "--k", "0.8", "--json"], capture_output=True, text=True)
    assert p.returncode == 0 and "sampled-data limit" in p.stderr
    json.loads(p.stdout)  # stdout stays one JSON object
    from vpp.controllers import STIFF, VPPGains
    from vpp.performance import Performance
    from vpp.robot import load
    from vpp.sampling import SAMPLING_LIMIT, impedance_sampling_ratio, vpp_sampling_ratio

    assert vpp_sampling_ratio(VPPGains(), Performance(), 1e-3) == pytest.approx(0.4 * 3.14159265**2 / 4 / 1e-3 * 1e-3, rel=1e-6)
    assert (
        impedance_sampling_ratio(load("paper"), STIFF.kd, 1e-3) > SAMPLING_LIMIT > impedance_sampling_ratio(load("paper"), STIFF.kd, 1e-4)
    )
