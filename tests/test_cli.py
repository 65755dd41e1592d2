"""The `vpp` command line: JSON contracts (keys are stable), readable text, bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from vpp.cli import main

PULSE_KEYS = {
    "max_abs_x",
    "max_abs_error_m",
    "apparent_stiffness_n_per_m",
    "nominal",
    "back_to_nominal_s",
    "steps",
    "wall_s",
    "max_abs_x_between_samples",
    "effects",
    "saturated_s",
}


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


def test_pulse_with_no_push_a_length_and_plant_substeps(capsys) -> None:  # type: ignore[no-untyped-def]
    """--amplitude 0: no push, the run lasts --seconds exactly; --plant-substeps: max_abs_x_between_samples is over every
    plant step, so at least the control instants' max_abs_x; at 1 kHz the paper's loop shows nothing more between them."""
    d = _json(capsys, ["pulse", "--amplitude", "0", "--seconds", "1", "--control-rate", "1000", "--plant-substeps", "4", "--json"])
    assert set(d) == PULSE_KEYS and d["steps"] == 1000 and d["nominal"] is True
    assert all(b >= x - 1e-12 for b, x in zip(d["max_abs_x_between_samples"], d["max_abs_x"], strict=True))
    assert d["max_abs_x_between_samples"] == pytest.approx(d["max_abs_x"], rel=1e-3)
    d = _json(capsys, ["pulse", "--amplitude", "40", "--seconds", "1", "--json"])
    assert d["steps"] == 1650  # a push's run ends 0.5 s after it (1.65 s)


def test_pulse_with_a_real_arm_echoes_the_effects(capsys) -> None:  # type: ignore[no-untyped-def]
    """One period of delay at 1 kHz: the run with no push oscillates (the delayed loop needs about 1.22 kHz); at 1.3 kHz
    it does not. The effects come back under ``effects``, the time saturated under ``saturated_s``."""
    base = ["pulse", "--amplitude", "0", "--seconds", "2", "--delay-periods", "1", "--json"]
    slow = _json(capsys, [*base, "--control-rate", "1000"])
    fast = _json(capsys, [*base, "--control-rate", "1300"])
    assert set(slow) == PULSE_KEYS and slow["effects"]["delay_periods"] == 1 and slow["saturated_s"] == 0.0
    assert max(slow["max_abs_x"]) > 0.2 and max(fast["max_abs_x"]) < 0.1
    d = _json(capsys, ["pulse", "--amplitude", "40", "--seconds", "1.2", "--torque-limit", "15", "--payload", "0.2", "--json"])
    assert d["saturated_s"] > 0 and d["effects"]["torque_limit"] == 15.0 and d["effects"]["payload_kg"] == 0.2
    d = _json(capsys, ["pulse", "--amplitude", "0", "--seconds", "0.2", "--json"])
    assert d["effects"] == {"delay_periods": 0, "noise_q": 0.0, "noise_v": 0.0, "velocity_filter_hz": 0.0, "payload_kg": 0.0,
                            "torque_limit": 0.0, "seed": 0}  # fmt: skip


def test_stability_with_a_delay(capsys) -> None:  # type: ignore[no-untyped-def]
    d = _json(capsys, ["stability", "--delay-periods", "1", "--json"])
    assert d["delay_periods"] == 1 and 1200.0 < d["critical_rate_hz"] < 1250.0 and d["stable"] is False
    d = _json(capsys, ["stability", "--delay-periods", "1", "--control-rate", "1300", "--json"])
    assert d["stable"] is True


@pytest.mark.slow
def test_threshold_json_contract(capsys) -> None:  # type: ignore[no-untyped-def]
    d = _json(capsys, ["threshold", "--json"])
    assert set(d) == {"threshold_n", "bracket_n", "duration_s"} and d["duration_s"] == 0.1
    lo, hi = d["bracket_n"]
    assert d["threshold_n"] == lo and 0 < hi - lo <= 0.05


@pytest.mark.slow
def test_threshold_of_a_held_push(capsys) -> None:  # type: ignore[no-untyped-def]
    """--duration 1: a push held 1 s meets the steady-state balance, below the 0.1 s pulse's threshold, near Kv pi k / 4."""
    d = _json(capsys, ["threshold", "--duration", "1", "--json"])
    assert set(d) == {"threshold_n", "bracket_n", "duration_s"} and d["duration_s"] == 1.0
    assert 9.0 < d["threshold_n"] < 10.0


@pytest.mark.slow
def test_stability_json_has_the_margins(capsys) -> None:  # type: ignore[no-untyped-def]
    d = _json(capsys, ["stability", "--json"])
    assert {"spectral_radius", "stable", "critical_k", "critical_rate_hz", "critical_mode_abs", "critical_mode_lambda"} <= set(d)
    assert 0.7 < d["critical_k"] < 0.8 and 500.0 < d["critical_rate_hz"] < 1000.0 and d["critical_mode_abs"] < d["spectral_radius"]
    d = _json(capsys, ["stability", "--controller", "impedance", "--json"])
    assert d["critical_k"] is None and 1000.0 < d["critical_rate_hz"] < 2000.0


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
        (["pulse", "--amplitude", "0", "--seconds", "0"], "> 0"),
        (["pulse", "--amplitude", "0", "--plant-substeps", "0"], "must be an integer between"),
        (["pulse", "--amplitude", "0", "--plant-substeps", "2.5"], "not an integer"),
        (["wall", "--controller", "vpp", "--delay", "0.1"], "--delay applies only"),
        (["threshold", "--duration", "0"], "must be between"),
        (["wall", "--controller", "switched", "--delay", "-1"], ">= 0"),
        (["nosuch"], "invalid choice"),
        (["pulse", "--amplitude", "0", "--delay-periods", "-1"], "must be an integer between"),
        (["pulse", "--amplitude", "0", "--noise-v", "-1"], ">= 0"),
        (["stability", "--delay-periods", "1.5"], "not an integer"),
    ],
)
@pytest.mark.slow  # a Python process per case, about 15 s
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
    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text(encoding="utf-8")
    start, end = readme.index("<!-- figures:start"), readme.index("<!-- figures:end -->")
    block = readme[readme.index("\n", start) + 1 : end].strip()
    assert block == (root / "docs" / "README_SECTION.md").read_text(encoding="utf-8").strip()


def _cli(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "vpp", *argv], capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_the_cli_warns_exactly_when_the_sampled_loop_is_unstable() -> None:
    """The warning follows vpp.sampling's spectral radius: k = 0.8 at 1 kHz (1.14) and the stiff impedance at 1 kHz (1.32)
    warn; the paper's k = 0.4 (0.988) and the stiff impedance at 10 kHz do not. stdout stays one JSON object."""
    warned = _cli("pulse", "--amplitude", "1", "--k", "0.8", "--json")
    assert warned.returncode == 0 and "unstable under zero-order hold at 1000 Hz" in warned.stderr and "1.143" in warned.stderr
    json.loads(warned.stdout)
    quiet = _cli("pulse", "--amplitude", "1", "--json")
    assert quiet.returncode == 0 and quiet.stderr == ""
    stiff = _cli("wall", "--controller", "impedance", "--json")
    assert "stiff impedance is unstable" in stiff.stderr and "1.315" in stiff.stderr
    assert _cli("wall", "--controller", "impedance", "--control-rate", "10000", "--json").stderr == ""


def _imports(path: Path) -> set[str]:
    """The vpp modules a source file imports, at top level or inside functions."""
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("vpp")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("vpp"):
            out |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}  # `from vpp import cli` imports vpp.cli
    return out


def test_no_import_cycle_in_vpp() -> None:
    """The module graph of vpp/ (a package's __init__ counted as the package) has no cycle."""
    root = Path(__file__).resolve().parents[1]
    graph: dict[str, set[str]] = {}
    for path in (root / "vpp").rglob("*.py"):
        parts = path.relative_to(root).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        graph[name] = _imports(path)
    for name in graph:  # importing a submodule runs its package's __init__ first: not an edge of the module's own
        graph[name] = {m for m in graph[name] if m in graph and m != name and not name.startswith(m + ".")}
    state: dict[str, int] = {}

    def visit(n: str, stack: list[str]) -> None:
        state[n] = 1
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*stack[stack.index(m) :], m]))
            if m not in state:
                visit(m, [*stack, m])
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n, [n])


def test_every_subcommand_is_a_module_with_register() -> None:
    """Each module of SUBCOMMANDS registers one subcommand of its own name, bound to its own run()."""
    import argparse

    from vpp.cli.main import SUBCOMMANDS, build_parser

    names = [m.__name__.rsplit(".", 1)[1] for m in SUBCOMMANDS]
    assert {"pulse", "threshold", "wall", "figures", "sweep"} <= set(names)
    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    assert list(sub.choices) == names
    for m, name in zip(SUBCOMMANDS, names, strict=True):
        assert sub.choices[name].get_default("run") is m.run


def test_console_script_and_module_entry_point() -> None:
    """pyproject's `vpp = "vpp.cli:main"` resolves, and `python -m vpp --help` works."""
    import vpp.cli

    root = Path(__file__).resolve().parents[1]
    text = (root / "pyproject.toml").read_text(encoding="utf-8")
    scripts = text[text.index("[project.scripts]") :].split("\n[", 1)[0]
    (line,) = [ln for ln in scripts.splitlines() if ln.startswith("vpp = ")]
    module, func = line.split("=", 1)[1].strip().strip('"').split(":")
    assert module == "vpp.cli" and getattr(vpp.cli, func) is main
    p = subprocess.run([sys.executable, "-m", "vpp", "--help"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "figures" in p.stdout and "sweep" in p.stdout
