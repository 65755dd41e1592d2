"""The lessons: every lesson's headless check holds, the CLI works, and a lesson page serves its text to a real browser."""

from __future__ import annotations

import math
import re
import socket
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from lessons import LESSONS, catalog, load, modules
from lessons._text import FIGURE_DIR, agrees, figure_names, images, marked, repo_path, source, stale, unit, unmarked_decimals, write_figures
from lessons.kit import CheckFailed, Claims, markdown_text, run_check, start_page
from testkit.scripted import free_port, lean, wait_for

ROOT = Path(__file__).resolve().parents[1]

SECTIONS = ("## The picture", "## The live experiment", "## Exercises", "## Recap", "Proven, estimated, measured", "<details>")


@pytest.mark.parametrize(
    "number",
    # slow: 1 and 7 bisect thresholds, 9 the critical k and rate, 10 a payload, a noise level and a torque limit, 8 sweeps
    # Fig. 6 (20 s); 2, 4, 5 run 2-7 s of simulations
    [pytest.param(n, marks=pytest.mark.slow) if n in (1, 2, 4, 5, 7, 8, 9, 10) else n for n, _ in LESSONS],
    ids=[name for _, name in LESSONS],
)
def test_lesson_check_holds_and_its_text_quotes_what_it_measured(number: int) -> None:
    """Lesson N's check asserts its claims (CheckFailed otherwise), and every number its text quotes is what the check measured.

    Stale numbers: run ``python -m lessons --update-numbers``.
    """
    module = load(number)
    lines = module.check()
    assert lines and all(line.startswith(("ok", " ")) for line in lines)
    text = markdown_text(module)
    assert marked(text), f"lesson {number} quotes no measured number"
    raw = getattr(lines, "raw", None)  # the unformatted values, where the checks give them
    assert stale(text, lines.values, raw) == [], f"lesson {number}: stale numbers (python -m lessons --update-numbers)"


def test_a_quoted_number_is_compared_within_the_precision_the_text_gives_it() -> None:
    """ "10.72" matches a measured 10.7249 and a measured "10.73" (last-digit round-off), not 10.7252 or "10.74" (a real change)."""
    assert unit("10.72") == pytest.approx(0.01) and unit("87") == 1.0 and unit("5e-07") == pytest.approx(1e-7)
    assert unit("\u22120.5") == pytest.approx(0.1)
    assert agrees("10.72", 10.7249) and agrees("10.72", 10.7151) and not agrees("10.72", 10.7252)
    assert agrees("10.72", "10.73") and agrees("10.72", "10.71") and not agrees("10.72", "10.74")
    assert agrees("87", 86.6) and not agrees("87", 86.4)
    assert not agrees("1e-13", "5e-07")  # a round-off-level number quoted as a value: a bound belongs in the text instead
    text = "x = 10.72<!--=a--> and 87<!--=b-->"
    assert stale(text, {"a": "10.73", "b": "87"}) == []
    assert stale(text, {"a": "10.74", "b": "87"}) == ["a: quoted 10.72, measured 10.74"]
    assert stale(text, {"a": "10.73", "b": "87"}, {"a": 10.7252, "b": 87.0}) == ["a: quoted 10.72, measured 10.73"]


@pytest.mark.parametrize(
    "number",
    # slow: lesson 7's figures bisect thresholds, lesson 9's and 10's run the sampled loop (about 8 s)
    [pytest.param(n, marks=pytest.mark.slow) if n in (7, 9, 10) else n for n, _ in LESSONS],
    ids=[name for _, name in LESSONS],
)
def test_every_image_a_lesson_shows_exists_and_its_figures_make_the_ones_it_references(number: int, tmp_path: Path) -> None:
    """Every image a text embeds is a file the package ships (read through importlib.resources, as an installed package
    reads it); a lesson with figures() makes every lessons/figures/ PNG its text embeds.

    The committed PNGs: ``python -m lessons --figures``; each below 150 kB. Every lesson shows at least one figure.
    """
    module = load(number)
    text = markdown_text(module)
    shown = images(text)
    assert shown, f"lesson {number} shows no figure"
    for src in shown:
        path = repo_path(f"lessons/{module.MARKDOWN}", src)
        found = source(path) if path is not None else None
        assert found is not None, f"lesson {number} embeds {src}, which the package does not ship"
        size = len(found.read_bytes())
        assert size < 150_000, f"{src}: {size} bytes (keep lesson figures below 150 kB)"
    wanted = figure_names(text)
    if hasattr(module, "figures"):
        made = {p.name for p in write_figures(module, tmp_path)}
        assert set(wanted) <= made, f"lesson {number}: its text embeds {sorted(set(wanted) - made)}, which figures() does not make"
        assert all(name.startswith(f"l{number:02d}_") for name in made)
        assert all((FIGURE_DIR / name).is_file() for name in made), f"lesson {number}: run python -m lessons --figures and commit"
    else:
        assert wanted == [], f"lesson {number} embeds {wanted} from lessons/figures/ but defines no figures()"


@pytest.mark.parametrize("number", [n for n, _ in LESSONS], ids=[name for _, name in LESSONS])
def test_every_decimal_in_a_text_is_generated_and_the_lesson_has_its_parts(number: int) -> None:
    """A decimal in the prose is a result and carries its marker; inputs live in math. Each lesson has the parts of a lesson."""
    text = markdown_text(load(number))
    assert unmarked_decimals(text) == []
    for part in SECTIONS:
        assert part in text, f"lesson {number} lacks {part!r}"
    outside = ("SPEC", "PERF" + ".md", "shared" + "/")  # files outside this repository (spelt apart so a search finds only real citations)
    assert not any(name in text for name in outside)
    exercises = text.split("## Exercises", 1)[1].split("<details><summary>Answers</summary>", 1)[0]
    assert 2 <= len(re.findall(r"^\d\. ", exercises, flags=re.M)) <= 6, f"lesson {number}: 2-6 numbered exercises"
    answers = text.split("## Exercises", 1)[1].split("## Recap", 1)[0]
    assert "<details><summary>Answers</summary>" in answers and marked(answers), f"lesson {number}: answers"


def test_every_lesson_has_text_title_and_entry_points() -> None:
    """Each lesson module has NUMBER/TITLE, a Markdown text starting with its title, check(), build() and main()."""
    index = (ROOT / "lessons" / "README.md").read_text(encoding="utf-8")
    for (number, name), module in zip(LESSONS, modules(), strict=True):
        assert module.NUMBER == number and module.__name__ == f"lessons.{name}"
        text = markdown_text(module)
        assert text.startswith(f"# Lesson {number} — {module.TITLE}")
        assert f"python -m lessons.{name} --check" in text
        assert module.MARKDOWN in index and f"lessons.{name}" in index
        for fn in ("check", "build", "main"):
            assert callable(getattr(module, fn))
    entries = catalog()
    assert [e["number"] for e in entries] == [n for n, _ in LESSONS]
    assert all((ROOT / str(e["markdown"])).is_file() for e in entries)


def test_failed_claims_give_a_clear_message_and_exit_code(capsys: pytest.CaptureFixture[str]) -> None:
    """A false claim makes the check raise CheckFailed naming the claim, and the CLI return 1."""
    c = Claims("lesson 99")
    c.claim(True, "true claim")
    c.claim(False, "rho(0) = rho0 (off by 1e-3)")
    with pytest.raises(CheckFailed, match=r"lesson 99: 1 claim\(s\) failed:\n  rho\(0\) = rho0 \(off by 1e-3\)"):
        c.done()
    fake = ModuleType("lessons.l99_fake")
    fake.NUMBER, fake.TITLE = 99, "Fake"  # type: ignore[attr-defined]

    def bad_check() -> list[str]:
        raise CheckFailed("lesson 99: 1 claim(s) failed:\n  the claim")

    fake.check = bad_check  # type: ignore[attr-defined]
    assert run_check(fake) == 1
    assert "FAILED" in capsys.readouterr().out


@pytest.mark.slow
def test_cli_check_and_list_in_a_subprocess() -> None:
    """`python -m lessons.l03_potential --check` exits 0; `python -m lessons --list` lists all lessons; a bad number exits 2."""
    done = subprocess.run([sys.executable, "-m", "lessons.l03_potential", "--check"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "all claims hold" in done.stdout
    listed = subprocess.run([sys.executable, "-m", "lessons", "--list"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0, listed.stderr
    assert all(f"lessons.{name}" in listed.stdout for _, name in LESSONS)
    by_number = subprocess.run([sys.executable, "-m", "lessons", "3", "--check"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert by_number.returncode == 0 and "all claims hold" in by_number.stdout, by_number.stderr
    bad = subprocess.run([sys.executable, "-m", "lessons", "42"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "no lesson 42" in bad.stderr


def _wait_port_free(port: int, timeout: float = 10.0) -> bool:
    """True once nothing listens on 127.0.0.1:port any more (connections refused).

    A plain bind (``port_is_free``) can still fail for a minute after a browser
    was connected, because the closed connections sit in TIME_WAIT; what matters
    is that the server stopped listening.
    """

    def refused() -> bool:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1.0):
                return False
        except ConnectionRefusedError:
            return True
        except OSError:
            return False

    try:
        wait_for(refused, timeout, f"nothing to listen on port {port}")
    except AssertionError:
        return False
    return True


@pytest.mark.slow
def test_lesson_page_serves_its_text_and_live_numbers(browser: object) -> None:
    """Lesson 1's page on 127.0.0.1 shows its Markdown and the readout its worker computed, reacts to a slider; stop() frees the port."""
    module = load(1)
    port = free_port()
    page = start_page(module, "127.0.0.1", port)
    try:
        tab = browser.new_page()  # type: ignore[attr-defined]
        try:
            tab.goto(lean(f"http://127.0.0.1:{port}/"), timeout=30_000)
            tab.get_by_text("Lesson 1 — The funnel").first.wait_for(timeout=30_000)
            tab.get_by_text("the performance function (3)", exact=False).first.wait_for(timeout=30_000)
            # the readout is written by the background worker after running the 10 N pulse experiment
            tab.get_by_text("max|x_x| = 0.40", exact=False).first.wait_for(timeout=30_000)
            # move the FE slider (its number box) to 40 N: the worker reruns and the arm leaves the funnel
            boxes = tab.locator("input[type=text]")
            fe = next(boxes.nth(i) for i in range(boxes.count()) if boxes.nth(i).input_value() == "10")
            fe.fill("40")
            fe.press("Enter")
            tab.get_by_text("FE = 40.0 N: contact reaction", exact=False).first.wait_for(timeout=30_000)
        finally:
            tab.close()
    finally:
        page.stop()
    assert _wait_port_free(port), f"port {port}: the lesson server still listens after page.stop()"


@pytest.mark.slow
def test_pages_build_headless() -> None:
    """Every lesson page builds for a tab (a scripted one: widgets, plots, the arm) and stops cleanly without a browser."""
    from testkit.scripted import TabThread, wait_for

    for module in modules():
        port = free_port()
        page = start_page(module, "127.0.0.1", port)
        try:
            with TabThread(f"ws://127.0.0.1:{port}/").start() as tab:
                tab.wait_for(lambda t: len(t.uuid) >= 1, what=f"lesson {module.NUMBER}'s widgets")
                wait_for(lambda page=page: page.tabs, what="the tab's page")
            assert not page.errors, f"lesson {module.NUMBER}: {page.errors}"
        finally:
            page.stop()
        # nothing listens any more (the scripted tab's closed connection may hold the port in TIME_WAIT a while)
        assert _wait_port_free(port), f"lesson {module.NUMBER}: port {port} still listened on after stop()"


@pytest.mark.parametrize("number", [n for n, _ in LESSONS], ids=[name for _, name in LESSONS])
def test_every_exercise_is_placed_and_graded_right_at_its_answer_and_wrong_beyond_its_tolerance(number: int) -> None:
    """A lesson declares >= 2 EXERCISES; each is placed once in its text by ``<!--exercise:KEY-->`` and every placed one is
    declared; keys are unique across the tutorial; each answer is graded right at the answer and wrong at answer +- 3 tol."""
    from lessons.exercises import by_key, placed, right

    module = load(number)
    declared = by_key(getattr(module, "EXERCISES", ()))
    assert len(declared) >= 2, f"lesson {number}: {len(declared)} exercise(s), at least 2 wanted"
    where = placed(markdown_text(module))
    assert sorted(where) == sorted(declared), f"lesson {number}: placed {where}, declared {sorted(declared)}"
    assert all(key.startswith(f"l{number:02d}_") for key in declared), f"lesson {number}: keys lNN_what"
    for ex in declared.values():
        assert right(ex, repr(ex.value)) is True, f"{ex.key}: the answer itself is graded wrong"
        for off in (-3.0 * ex.tol, 3.0 * ex.tol):
            assert right(ex, repr(ex.value + off)) is False, f"{ex.key}: {ex.value + off} (3 tol away) graded right"
        assert right(ex, "not a number") is None


def test_math_is_rendered_as_a_reader_expects() -> None:
    """An equation's number sits apart from its formula (right-aligned by the style), the limits of max/min/sup go under
    them in display math and beside them inline, and \\operatorname{tr} is an identifier applied to its argument."""
    from lessons._text import STYLE, render_html, render_inline

    out = render_html("$$\\dot L = -s^\\top K_v s . \\tag{36}$$")
    assert '<div class="math tagged" id="eq-36">' in out and out.count("(36)") == 1
    assert '</math><span class="eqno">(36)</span></div>' in out, out
    assert ".math.tagged{display:flex" in STYLE and ".eqno{flex:none" in STYLE
    display = render_html("$$\\max_{t,i}|s_i| = \\operatorname{tr}\\Phi$$")
    assert '<munder><mo movablelimits="true">max</mo>' in display and "<msub><mo>max" not in display
    assert "<mi>tr</mi><mo>\u2061</mo>" in display and "<mo>tr</mo>" not in display
    inline = render_inline("$\\max_{t} x$ and $\\operatorname{tr}\\Phi$")
    assert "<msub><mo>max</mo>" in inline and "<mi>tr</mi>" in inline


def test_an_answer_is_graded_by_its_cells_without_the_answer_in_the_grading_data() -> None:
    """The cells rule accepts exactly the values within one tolerance of the answer (in units of the tolerance, as the
    site's script computes it), and what the site publishes (lessons.exercises.grading_data) does not spell the answer: it
    gives the answer modulo the tolerance (the digits below it), not the cell."""
    import json
    import random

    from lessons.exercises import Exercise, grading_data, right

    rng = random.Random(7)
    for _ in range(300):
        tol = 10.0 ** rng.randint(-3, 1) * rng.choice((1.0, 2.0, 5.0))
        answer = rng.choice((-1.0, 1.0)) * tol * rng.uniform(10.0, 1e5)  # a graded answer is many tolerances from 0
        ex = Exercise("t_cells", "?", lambda a=answer: a, tol)
        for off in (rng.uniform(-2.5, 2.5) for _ in range(20)):
            v = answer + off * tol
            inside = abs(v / tol - answer / tol) <= 1.0
            if abs(abs(v / tol - answer / tol) - 1.0) > 1e-9:  # away from the interval's two ends (round-off decides there)
                assert right(ex, repr(v)) is inside, (answer, tol, v)
        published = grading_data(ex)
        assert set(json.loads(published)) == {"tol", "cells"}
        spelled = f"{answer:.{max(0, 3 - math.floor(math.log10(abs(answer) + 1e-300)))}f}"[:6]
        assert repr(answer) not in published and spelled not in published, (answer, published)
