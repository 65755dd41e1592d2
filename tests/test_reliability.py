"""What a tab may send to the app (app.serve.guard) and what the others see meanwhile: forged, malformed, oversized,
too fast. Scripted websocket tabs (testkit/scripted.py) speak viser's protocol to an in-process App.

No timings: a refusal is seen (a notification, a log line) or a later message of the same tab applies (a tab's
messages are taken in order, so the earlier ones were taken by then). The floods' figures, a bystander's real-time
factor among them, are benchmarks/flood.py's.
"""

from __future__ import annotations

import contextlib
import logging
import math
import socket
import subprocess
import sys
import time
import types
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from helpers import WAIT_S, view_of

from app.page.panel import SPEED
from app.serve import guard
from app.serve.server import App, fair_share
from testkit.scripted import TabThread, click, encode, free_port, update, wait_for
from vpp.disturbances import Pulse, SpringObstacle
from vpp.errors import InvalidParameter

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def shared() -> Iterator[App]:
    a = App(port=free_port(), shared=True).start()
    try:
        yield a
    finally:
        a.stop()


def ws_url(a: App) -> str:
    assert a.server is not None
    return f"ws://127.0.0.1:{a.server.get_port()}"


def panel_received(t: Any) -> bool:
    """The panel's widgets arrive as they are made: its first tab's (Push), then Task's (speed) and Record's (timeline)."""
    return all(label in t.uuid for label in ("Spring obstacle", SPEED, "timeline [s]"))


@contextlib.contextmanager
def opened_tab(a: App) -> Iterator[tuple[TabThread, Any]]:
    """A scripted tab with its widgets received, closed on leaving: (tab, its session) (the shared one with --shared)."""
    before = set(a.sessions)
    with TabThread(ws_url(a)).start() as tab:
        tab.wait_for(panel_received, WAIT_S, "the panel")
        if a.shared:
            yield tab, a.sessions["shared"]
            return
        (key,) = wait_for(lambda: set(a.sessions) - before, WAIT_S, "its session")
        yield tab, a.sessions[key]


def runs_on(s: Any, seconds: float = 0.2, timeout: float = WAIT_S) -> None:
    """Session ``s`` advances by ``seconds`` of simulated time (within a generous ``timeout`` of wall clock)."""
    t0 = s.t
    wait_for(lambda: s.t > t0 + seconds, timeout, f"the session to run {seconds} s on")


# ----------------------------------------------------------------------------- only values, of the widget's type
@pytest.mark.slow
def test_a_value_update_applies_and_a_forged_internal_property_is_refused(app: App, caplog: pytest.LogCaptureFixture) -> None:
    with opened_tab(app) as (tab, s):
        speed = tab.tab.uuid[SPEED]
        with caplog.at_level(logging.WARNING, logger="vpp-app"):
            tab.send(update(speed, update_cb=[], sync_cb=None))
            tab.send(update(speed, value=0.5, min=-1e9))  # a value with a forged bound: refused as a whole
            wait_for(lambda: caplog.text.count("a tab sets only values") >= 2, WAIT_S, "both refusals")
        assert s.speed == 1.0
        tab.send(update(speed, value=0.5))
        wait_for(lambda: s.speed == 0.5, WAIT_S, "the value")  # the widget still works


@pytest.mark.slow
def test_the_shared_speed_slider_survives_a_forged_callback_property(shared: App) -> None:
    """--shared: a forged {"update_cb": ...} used to make the shared slider ignore every tab until restart."""
    with opened_tab(shared) as (a, s), opened_tab(shared) as (b, _):
        speed = a.tab.uuid[SPEED]
        a.send(update(speed, update_cb=[], _impl=None), update(speed, value=0.5))
        wait_for(lambda: s.speed == 0.5, WAIT_S, "A's value after its forged message")
        b.send(update(speed, value=1.5))
        wait_for(lambda: s.speed == 1.5, WAIT_S, "B's value")


@pytest.mark.parametrize(
    "value, why",
    [
        ("fast", "takes a number"),
        ([1.0, 2.0], "takes a number"),
        (None, "takes a number"),
        (float("nan"), "finite"),
        (float("inf"), "finite"),
        (-float("inf"), "finite"),
        (1e308, "between"),
    ],
)
@pytest.mark.slow
def test_a_bad_slider_value_is_refused_with_a_notification(app: App, value: Any, why: str) -> None:
    with opened_tab(app) as (tab, s):
        tab.send(update(tab.tab.uuid[SPEED], value=value))
        notes = tab.wait_for(lambda t: [n for n in t.notifications if "refused" in n[0]], WAIT_S, "a refusal notification")
        assert why in notes[0][1]
        assert s.speed == 1.0


@pytest.mark.slow
def test_wrong_lengths_options_and_clicks_are_refused(app: App) -> None:
    with opened_tab(app) as (tab, s):
        u = tab.tab.uuid
        target, robot = s.target, s.robot_name

        def notified(text: str) -> Any:
            return tab.wait_for(lambda t: any(text in b for _, b in t.notifications), WAIT_S, f"the notification {text!r}")

        tab.send(update(u["target p_df [m]"], value=[0.1, 0.2]))  # two of three
        notified("takes 3 values")
        time.sleep(guard.NOTIFY_EVERY_S)  # the stimulus's spacing: a tab is notified at most once per NOTIFY_EVERY_S
        tab.send(update(u["robot"], value="a robot that does not exist"))  # not one of the dropdown's options
        notified("has no option")
        tab.send(update(u["Spring obstacle"], value="yes"), update(u[SPEED], value=0.5))  # a click is True
        wait_for(lambda: s.speed == 0.5, WAIT_S, "the value sent after the forged click")
        assert s.target == target and s.robot_name == robot
        assert not any(isinstance(d, SpringObstacle) for d in s.sim.disturbances)


@pytest.mark.slow
def test_a_disabled_widget_takes_no_value(app: App) -> None:
    """The timeline slider is disabled while the run plays: a forged update is refused."""
    with opened_tab(app) as (tab, s):
        tab.send(update(tab.tab.uuid["timeline [s]"], value=0.5))
        tab.wait_for(lambda t: any("disabled" in b for _, b in t.notifications), WAIT_S, "the refusal")
        assert s.scrub_t is None


@pytest.mark.slow
def test_another_tabs_widget_cannot_be_driven(app: App) -> None:
    with opened_tab(app) as (a, sa), opened_tab(app) as (b, sb):
        assert a.tab.uuid[SPEED] != b.tab.uuid[SPEED]
        b.send(update(a.tab.uuid[SPEED], value=0.3), update(b.tab.uuid[SPEED], value=0.7))  # B forges A's widget, then its own
        wait_for(lambda: sb.speed == 0.7, WAIT_S, "B's own value")
        assert sa.speed == 1.0
        a.send(update(a.tab.uuid[SPEED], value=0.3))
        wait_for(lambda: sa.speed == 0.3, WAIT_S, "A's own edit (edits share a part of the worker: it may wait its turn)")
        assert sb.speed == 0.7  # tabs are isolated


@pytest.mark.slow
def test_a_push_direction_that_overflows_is_refused(app: App) -> None:
    """(1e308, 1e308, 1e308) has an infinite norm: normalised it was (0, 0, 0), a push accepted silently."""
    with pytest.raises(InvalidParameter, match="too large"):
        from vpp.disturbances import unit

        unit("direction", (1e308, 1e308, 1e308))
    with opened_tab(app) as (tab, s):
        tab.send(update(tab.tab.uuid["pulse direction"], value=[1e308, 1e308, 1e308]))
        panel = view_of(app, s).own_panel
        wait_for(lambda: tuple(panel.direction.value) == (1e308, 1e308, 1e308), WAIT_S, "the direction")
        tab.send(click(tab.tab.uuid["Push along direction"]))
        tab.wait_for(lambda t: any("too large" in b for _, b in t.notifications), WAIT_S, "the refusal")
        assert not any(isinstance(d, Pulse) for d in s.sim.disturbances)


# ----------------------------------------------------------------------------- what a refusal costs
@pytest.mark.slow
def test_a_refused_value_costs_a_bounded_log_line(app: App, caplog: pytest.LogCaptureFixture) -> None:
    """A string of 60 kB (under the size limit) as a slider value, 50 times: a few short lines, not 3 MB of log."""
    with opened_tab(app) as (tab, s):
        with caplog.at_level(logging.INFO):
            tab.send(*[update(tab.tab.uuid[SPEED], value="x" * 60_000)] * 50, update(tab.tab.uuid[SPEED], value=0.5))
            wait_for(lambda: s.speed == 0.5, WAIT_S, "the good value sent after the 50")
        text = caplog.text
        assert "refused" in text
        assert len(text) < 50 * 400  # at most a few hundred bytes per refusal, and most are not logged
        assert len([r for r in caplog.records if "refused" in r.getMessage()]) <= guard.LOG_BURST + 1


@pytest.mark.slow
def test_a_message_over_the_size_limit_closes_only_its_sender(app: App) -> None:
    with opened_tab(app) as (a, _), opened_tab(app) as (b, sb):
        a.send(update(a.tab.uuid[SPEED], value="x" * (guard.MAX_MESSAGE_BYTES + 1)))
        a.wait_for(lambda t: t.closed, WAIT_S, "the sender's connection to close")
        assert "1009" in str(a.tab.closed)
        runs_on(sb)  # the other tab's session runs on
        b.send(update(b.tab.uuid[SPEED], value=0.5))
        wait_for(lambda: sb.speed == 0.5, WAIT_S, "the other tab's value")


@pytest.mark.slow
def test_malformed_msgpack_closes_only_its_sender(app: App) -> None:
    with opened_tab(app) as (a, _), opened_tab(app) as (b, sb):
        a.send(b"\xc1\xff not msgpack")
        a.wait_for(lambda t: t.closed, WAIT_S, "the sender's connection to close")
        runs_on(sb)


@pytest.mark.slow
def test_message_types_a_page_never_sends_are_dropped(app: App) -> None:
    with opened_tab(app) as (tab, s):
        tab.send(encode({"type": "ShareUrlRequest"}), encode({"type": "GuiCloseModalMessage", "uuid": "x"}))
        tab.send(update(tab.tab.uuid[SPEED], value=0.5))
        wait_for(lambda: s.speed == 0.5, WAIT_S, "the edit (edits share a part of the worker: it may wait its turn)")
        assert tab.tab.closed is None


# ----------------------------------------------------------------------------- how fast
@pytest.mark.slow
def test_clicks_are_limited_per_button_and_values_coalesced(app: App) -> None:
    """500 forged obstacle clicks at once add about one obstacle per CLICK_EVERY_S; 200 slider values end at the last."""
    with opened_tab(app) as (tab, s):
        t0 = time.monotonic()
        tab.send(*[click(tab.tab.uuid["Spring obstacle"])] * 500)
        speeds = [0.1 + 0.001 * i for i in range(200)] + [0.7]
        tab.send(*[update(tab.tab.uuid[SPEED], value=v) for v in speeds])
        tab.wait_for(lambda t: s.speed == 0.7, WAIT_S, "the last speed")
        elapsed = time.monotonic() - t0
        n = sum(isinstance(d, SpringObstacle) for d in s.sim.disturbances)
        assert 1 <= n <= elapsed / guard.CLICK_EVERY_S + 2


@pytest.mark.slow
def test_a_tab_closing_while_the_ticker_runs_does_not_stop_it(app: App, monkeypatch: pytest.MonkeyPatch) -> None:
    """A tab that closes mid-tick (its disconnect callback runs while the ticker is between two sessions) must not
    stop the ticker: every other tab of the process depends on it. Reproduced deterministically: the first
    session's publish closes the second one's view inside the tick."""
    with opened_tab(app) as (tab1, s1), opened_tab(app) as (tab2, s2):
        key1 = next(k for k, v in app.views.items() if v.session is s1)
        key2 = next(k for k, v in app.views.items() if v.session is s2)
        keys = list(app.views)
        assert keys.index(key1) < keys.index(key2)  # the tick reaches s1 first
        view1 = app.views[key1]
        publish = view1.publish
        closed = []

        def publish_and_close(fault: Any) -> None:
            if not closed:
                closed.append(True)
                app._disconnect(types.SimpleNamespace(client_id=key2))  # type: ignore[arg-type]
            publish(fault)

        monkeypatch.setattr(view1, "publish", publish_and_close)
        wait_for(lambda: closed, what="the mid-tick close")
        t0, ticks0 = s1.t, app.ticks
        wait_for(
            lambda: app.ticks > ticks0 + 10 and s1.t > t0 + 0.5, WAIT_S, f"ten ticks and half a second of the run (from {ticks0}, {t0})"
        )
        assert app._thread is not None and app._thread.is_alive(), "the ticker died"


def test_fair_share_slows_only_the_sessions_over_their_share() -> None:
    """Max-min fairness: under the budget nobody is slowed; over it, the cheap run at 1x and the costly share what is left."""
    assert fair_share({"a": 0.1, "b": 0.2}, 0.6) == {"a": 1.0, "b": 1.0}
    f = fair_share({"a": 0.1, "b": 0.1, "hog": 5.0}, 0.6)
    assert f["a"] == 1.0 and f["b"] == 1.0
    assert f["hog"] == pytest.approx(0.4 / 5.0)
    f = fair_share({"a": 0.1, "h1": 1.0, "h2": 2.0}, 0.6)
    assert f["a"] == 1.0
    assert f["h1"] * 1.0 == pytest.approx(0.25) and f["h2"] * 2.0 == pytest.approx(0.25)  # equal caps
    assert 0.1 + f["h1"] * 1.0 + f["h2"] * 2.0 == pytest.approx(0.6)


@pytest.mark.slow
@pytest.mark.parametrize("label, values", [("Spring obstacle", None), ("robot", "ur5,paper")])
def test_a_bystander_runs_on_while_another_tab_floods(app: App, label: str, values: str | None) -> None:
    """The issue's attack: 10,000 forged "Spring obstacle" clicks from one tab (another process); and 10,000 robot
    menu changes (a scene rebuild each). While the forger is still connected, the other tab on this App (same process,
    same ticker) sees its run go on: its session advances a second and its page (the status line) shows it; a
    value it sends applies. How close to real time the bystander stays is benchmarks/flood.py's figure (--floods
    obstacle,robot; it asks >= 0.95x)."""
    with opened_tab(app) as (bystander, s):
        forger = None
        try:
            forger = subprocess.Popen(
                [sys.executable, "-m", "testkit.scripted", "flood", ws_url(app), label, "10000", *([values] if values else [])],
                cwd=HERE.parent,  # the checkout's root: testkit is not installed
                stdout=subprocess.PIPE,
                text=True,
            )
            assert forger.stdout is not None
            assert forger.stdout.readline().startswith("flooding")
            shown = len(bystander.tab.sim)
            runs_on(s, 1.0)
            bystander.wait_for(lambda t: len(t.sim) > shown + 1 and t.sim[-1][1] > t.sim[shown][1], WAIT_S, "its page to show the run")
            bystander.send(update(bystander.tab.uuid[SPEED], value=0.5))
            wait_for(lambda: s.speed == 0.5, WAIT_S, "the bystander's value during the flood")
            assert forger.poll() is None, "the forger left before the checks: nothing was measured beside it"
        finally:
            if forger is not None:
                forger.kill()
                forger.wait()


# ----------------------------------------------------------------------------- HTTP and sockets
@pytest.mark.slow
def test_no_file_leaks_through_path_traversal(app: App) -> None:
    assert app.server is not None
    port = app.server.get_port()
    for path in ("/../../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/..%2f..%2fetc/passwd", "/..\\..\\etc\\passwd"):
        with socket.create_connection(("127.0.0.1", port), timeout=5) as c:
            c.sendall(f"GET {path} HTTP/1.1\r\nHost: x\r\n\r\n".encode())
            answer = c.recv(65536)
        assert b"root:" not in answer
        assert answer.startswith(b"HTTP/1.1 404") or answer.startswith(b"HTTP/1.1 400"), answer[:40]


@pytest.mark.slow
def test_idle_sockets_do_not_block_a_real_tab(app: App) -> None:
    assert app.server is not None
    idle = [socket.create_connection(("127.0.0.1", app.server.get_port()), timeout=5) for _ in range(200)]
    try:
        with opened_tab(app) as (_, s):
            runs_on(s)
    finally:
        for c in idle:
            c.close()


@pytest.mark.slow
def test_a_tab_that_closes_while_its_view_is_built_leaves_no_session(app: App, monkeypatch: pytest.MonkeyPatch) -> None:
    """The connect callback builds the view while the tab may already be gone (its disconnect callback then
    finds nothing to drop): replayed deterministically, the tab closes inside the build. No session is left."""
    before = set(app.sessions)
    add = app._add_view
    seen: list[Any] = []
    built: list[Any] = []

    def add_after_the_tab_closed(key: Any, scope: Any, session: Any) -> None:
        seen.append(key)
        tab.stop()
        assert app.server is not None
        wait_for(lambda: key not in app.server.get_clients(), WAIT_S, "the server forgetting the tab")
        add(key, scope, session)
        built.append(key)

    tab = TabThread(ws_url(app))  # named before it connects: the connect callback (another thread) may run before start returns
    monkeypatch.setattr(app, "_add_view", add_after_the_tab_closed)
    try:
        tab.start()
        wait_for(lambda: built, WAIT_S, "the connect callback to build the view")
        # no session beyond those there before (one of which may still be going: a tab an earlier test of the module closed)
        wait_for(lambda: not set(app.sessions) - before, WAIT_S, "no session left: the closed tab's session was kept (and ticked forever)")
    finally:
        monkeypatch.setattr(app, "_add_view", add)
        tab.stop()


@pytest.mark.slow
def test_connect_churn_frees_the_sessions(app: App) -> None:
    before = len(app.sessions)
    for _ in range(30):
        with TabThread(ws_url(app)).start() as tab:
            tab.wait_for(lambda t: t.received > 0, WAIT_S, "the first frame")
    wait_for(lambda: len(app.sessions) == before, WAIT_S, "every session to be freed")


@pytest.mark.slow
def test_the_page_itself_is_served(app: App) -> None:
    assert app.server is not None
    with urllib.request.urlopen(f"http://127.0.0.1:{app.server.get_port()}/", timeout=10) as r:
        assert r.status == 200 and b"<html" in r.read(2000).lower()
    with pytest.raises(urllib.error.HTTPError):
        urllib.request.urlopen(f"http://127.0.0.1:{app.server.get_port()}/no-such-file.js", timeout=10)
    assert math.isfinite(app.period)


# ----------------------------------------------------------------------------- issue 27: no edit blocks another tab
def _free_elsewhere(lock: Any) -> bool:
    """True iff another thread can take ``lock`` right now (so this thread does not hold it)."""
    import threading

    got: list[bool] = []

    def probe() -> None:
        ok = lock.acquire(timeout=0.5)
        got.append(ok)
        if ok:
            lock.release()

    t = threading.Thread(target=probe)
    t.start()
    t.join()
    return got[0]


def test_a_gain_or_funnel_edit_computes_outside_the_session_lock(monkeypatch: pytest.MonkeyPatch) -> None:
    """The control rate is computed with Session.lock free, and the readout's sampled-data figures in the check pool's
    thread (app.live.checks), never in the edit's: the ticker (which advances under that lock) never waits on a
    computing callback, nor the callback on the check."""
    import threading

    from app.live import checks
    from app.live import lane as lane_mod
    from app.live.session import Session
    from vpp.robot import fresh_robot
    from vpp.sampling import control_rate

    s = Session()
    seen: list[tuple[str, bool, str]] = []
    rate_for, check = lane_mod.Lane.rate_for, checks.check

    def spy_rate(self: Any, *a: Any) -> float:
        seen.append(("rate", _free_elsewhere(s.lock), threading.current_thread().name))
        return rate_for(self, *a)

    def spy_check(key: Any) -> Any:
        seen.append(("stability", _free_elsewhere(s.lock), threading.current_thread().name))
        return check(key)

    monkeypatch.setattr(lane_mod.Lane, "rate_for", spy_rate)
    monkeypatch.setattr(checks, "check", spy_check)
    s.set_gains(k=0.7)
    s.set_performance(rho_inf=0.004)
    assert s.checks.settle()
    assert {kind for kind, _, _ in seen} == {"rate", "stability"}
    assert all(free for _, free, _ in seen), seen
    here = threading.current_thread().name
    assert all((thread == here) == (kind == "rate") for kind, _, thread in seen), seen  # the checks ran in the pool
    assert s.gains.k == 0.7 and s.performance.rho_inf == 0.004
    assert s.control_hz == control_rate("vpp", fresh_robot("paper"), s.gains, s.performance)


def test_the_closed_form_control_rate_is_vpps_verdict() -> None:
    """vpp.sampling.control_rate (vpp.zoh_loop's boundary, in closed form for the VPP family) gives the eigenvalue
    check's rate: the first of CONTROL_RATES at which zoh_stability over the task's poses is stable."""
    from vpp.controllers import VPPGains
    from vpp.laws import CONTROL_RATES
    from vpp.performance import Performance
    from vpp.robot import fresh_robot
    from vpp.sampling import control_rate, zoh_stability

    def by_eigenvalues(name: str, robot: Any, g: VPPGains, p: Performance) -> float:
        return next((r for r in CONTROL_RATES if zoh_stability(name, robot, g, p, r).stable), CONTROL_RATES[-1])

    robot = fresh_robot("paper")
    for k in (0.1, 0.4, 2.0, 8.0):
        for kv in (10.0, 30.0, 300.0):
            for rho_inf in (0.002, 0.005):
                g, p = VPPGains(k=k, kv=kv), Performance(rho_inf=rho_inf)
                for name in ("vpp", "ppc"):
                    assert control_rate(name, robot, g, p) == by_eigenvalues(name, robot, g, p)


def test_the_latest_gains_are_checked_once_while_one_computes_and_the_asker_pays() -> None:
    """StabilityChecks: an ask arriving while another one's figures are computed replaces any ask still waiting and
    returns at once; the pool takes the latest values next (a drag coalesces to its last value); each check's CPU
    time is charged to the payer of the edit that asked (app.live.costs)."""
    import threading

    from app.live import checks
    from app.live.costs import Payer
    from vpp.controllers import VPPGains
    from vpp.performance import Performance

    c = checks.StabilityChecks()
    gate, inside = threading.Event(), threading.Event()
    done: list[float] = []
    real = checks.check
    paid: dict[str, float] = {}

    def slow(key: checks.Key) -> Any:
        inside.set()
        gate.wait(60)
        assert key.gains is not None
        done.append(key.gains.k)
        t0 = time.thread_time()
        while time.thread_time() - t0 < 0.02:  # some CPU to charge
            pass
        return real(key)

    def payer(addr: str) -> Payer:
        return Payer(addr, lambda s: paid.__setitem__(addr, paid.get(addr, 0.0) + s))

    def key(k: float) -> checks.Key:
        return checks.key_of("vpp", "paper", VPPGains(k=k), Performance(), 1000.0)

    checks.check = slow  # type: ignore[assignment]
    try:
        c.want(key(0.51), payer("10.0.0.1"))
        assert inside.wait(5)
        for k in (0.61, 0.71, 0.81):  # return at once: the pool computes 0.51 meanwhile
            c.want(key(k), payer("10.0.0.2"))
            assert done == [], "want() waited for the check in flight"  # it is held at the gate until set below
        assert c.get(key(0.81)) is None  # not known yet: the readout says "checking…"
        gate.set()
        assert c.settle()
    finally:
        checks.check = real  # type: ignore[assignment]
    assert done == [0.51, 0.81]
    assert c.known(key(0.81)) is not None and c.known(key(0.71)) is None
    assert paid.get("10.0.0.1", 0.0) >= 0.02 and paid.get("10.0.0.2", 0.0) >= 0.02


def test_the_check_thread_rests_after_each_check_so_a_flood_of_values_gets_a_share_of_the_time(monkeypatch: pytest.MonkeyPatch) -> None:
    """After a check of t seconds the check thread sleeps t (1 - DUTY) / DUTY (at most REST_MAX_S) before the next:
    every new slider value is a new check, and back to back they would take the interpreter from the ticker."""
    from app.live import checks
    from vpp.controllers import VPPGains
    from vpp.performance import Performance

    clock = iter([10.0, 10.012, 20.0, 21.0])  # a check of 12 ms, then one of 1 s
    rests: list[float] = []
    # the check module's clock only: patching the time module itself would stop every other thread of this process
    # (the ticker of this file's app, which then dies at its next tick's perf_counter)
    clock_only = types.SimpleNamespace(perf_counter=lambda: next(clock), sleep=rests.append, monotonic=time.monotonic)
    monkeypatch.setattr(checks, "time", clock_only)
    monkeypatch.setattr(checks, "check", lambda key: None)
    c = checks.StabilityChecks()
    for k in (0.5, 0.6):  # run in this thread, as the pool's job does
        c._want = (checks.key_of("vpp", "paper", VPPGains(k=k), Performance(), 1000.0), None)
        c._run()
    assert rests == [pytest.approx(0.012 * (1 - checks.DUTY) / checks.DUTY), checks.REST_MAX_S]


def test_the_ticker_never_checks_stability_it_reads_the_pools_result(monkeypatch: pytest.MonkeyPatch) -> None:
    """A view's publish (the ticker) never calls vpp.sampling.zoh_stability: its readout shows "checking…" until the
    pool has the figures, then the figures."""
    import threading

    import viser

    from app.live import checks
    from app.live.session import Session
    from app.page import theory
    from app.page.view import View

    calls: list[str] = []
    real = checks.zoh_stability

    def spy(*a: Any, **k: Any) -> Any:
        calls.append(threading.current_thread().name)
        return real(*a, **k)

    monkeypatch.setattr(checks, "zoh_stability", spy)
    monkeypatch.setattr(theory, "zoh_stability", spy)
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        s = Session()
        gate = threading.Event()
        slow_check = checks.check

        def held(key: Any) -> Any:
            gate.wait(5)
            return slow_check(key)

        monkeypatch.setattr(checks, "check", held)
        s.set_gains(k=0.93)  # asks the pool, which waits on the gate
        view = View(server, s, server)
        for _ in range(view_mod_readout_every()):
            view.publish(None)
        assert theory.CHECKING in str(view.readouts.readout.content)
        gate.set()
        assert s.checks.settle()
        for _ in range(view_mod_readout_every()):
            view.publish(None)
        text = str(view.readouts.readout.content)
        assert theory.CHECKING not in text and "spectral radius" in text
        here = threading.current_thread().name
        assert here not in calls, calls  # no zoh_stability ran here: in the pool's thread, or its child (app.live.offload)
    finally:
        server.stop()


def view_mod_readout_every() -> int:
    from app.page.view import READOUT_EVERY

    return READOUT_EVERY


def test_a_csv_is_built_outside_the_lock_once_per_recording_state(monkeypatch: pytest.MonkeyPatch) -> None:
    from app.live import record
    from app.live.session import Session

    s = Session()
    s.advance(0.2)
    s.set_playing(False)
    built: list[bool] = []
    csv = record.Ring.csv

    def spy(self: Any, *a: Any) -> bytes:
        built.append(_free_elsewhere(s.lock))
        return csv(self, *a)

    monkeypatch.setattr(record.Ring, "csv", spy)
    first = s.csv()
    assert s.csv() is first and s._csv.built == 1  # paused: the same recording, served again
    s.set_playing(True)
    s.advance(0.1)
    assert s.csv() != first and s._csv.built == 2
    assert all(built)  # made here (before app.live.offload's children are ready): outside the lock; else in a child


def test_an_address_in_debt_waits_and_another_does_not() -> None:
    """app.serve.budget.Budgets: 3 CPU-s charged to an address with a rate and burst of 1 leave it 2 s in debt at most.
    (What is charged to it, a callback's CPU and a thread it hands work to, is test_edits'.)"""
    from app.serve.budget import Budgets

    b = Budgets(rate=1.0, burst=1.0)
    b.charge("a", 3.0)
    assert 1.5 < b.wait("a") <= 2.0 and b.wait("b") == 0.0  # in debt: it waits; another address does not


def test_viser_message_events_are_set_on_their_loop_only() -> None:
    """app.serve.viser_hooks.loop_safe_message_events: a push from the ticker's thread schedules the event's set on the
    loop (the waiters' deque is never walked from another thread) and still wakes the loop's waiter."""
    import asyncio
    import threading

    from viser.infra import _infra

    from app.serve import viser_hooks as vp

    vp.loop_safe_message_events()
    loop = asyncio.new_event_loop()
    buffer = _infra.AsyncMessageBuffer(loop, persistent_messages=False)  # as viser's server makes one
    event = buffer.message_event
    assert isinstance(event, vp.LoopSafeEvent)
    woke = threading.Event()

    async def waiter() -> None:
        await event.wait()
        woke.set()

    thread = threading.Thread(target=loop.run_until_complete, args=(waiter(),))
    thread.start()
    wait_for(lambda: event._waiters, WAIT_S, "the loop's waiter")  # asyncio.Event's own list of waiters
    event.set()  # from this thread, not the loop's
    assert woke.wait(5)
    thread.join(5)


def test_a_ticks_pushes_wake_the_loop_once_and_every_buffer_is_read() -> None:
    """app.serve.viser_hooks.wakeups_batched (the ticker's tick): 20 views' atomic blocks of pushes from the ticker's thread
    wake their loop with one scheduled call, not 20 (viser's atomic_end schedules one each), and every consumer wakes."""
    import asyncio
    import threading

    from viser.infra import _infra

    from app.serve import viser_hooks as vp

    vp.loop_safe_message_events()
    loop = asyncio.new_event_loop()
    buffers = [_infra.AsyncMessageBuffer(loop, persistent_messages=False) for _ in range(20)]
    woke: list[int] = []
    ready = threading.Event()

    async def waiters() -> None:
        async def one(i: int) -> None:
            await buffers[i].message_event.wait()
            woke.append(i)

        tasks = [asyncio.ensure_future(one(i)) for i in range(len(buffers))]
        ready.set()
        await asyncio.wait_for(asyncio.gather(*tasks), 5)

    calls = []
    schedule = loop.call_soon_threadsafe

    def counted(*args: Any, **kwargs: Any) -> Any:
        calls.append(args[0])
        return schedule(*args, **kwargs)

    loop.call_soon_threadsafe = counted  # this test's own loop, counted
    thread = threading.Thread(target=loop.run_until_complete, args=(waiters(),))
    thread.start()
    assert ready.wait(5)
    wait_for(lambda: all(b.message_event._waiters for b in buffers), WAIT_S, "the loop's 20 waiters")  # asyncio.Event's own list
    with vp.wakeups_batched():
        for b in buffers:
            b.atomic_start()  # what a view's publish does, from this thread: an atomic block of pushes
            b.message_event.set()  # what a push does
            b.message_event.set()  # a second message of the same frame adds nothing
            b.atomic_end()
        assert woke == [] and calls == []  # held until the tick ends
    thread.join(5)
    loop.close()
    assert len(calls) == 1 and sorted(woke) == list(range(20))
    loop.close()


def test_lesson_tabs_that_send_nothing_keep_their_place() -> None:
    """LessonPool.idle: a page with an open tab is never idle, however long its tab has sent nothing (a lesson tab is a
    tab: issue 33); once no request is in flight and no tab is open, it is."""
    from app.serve import pool as pool_mod

    p = pool_mod.LessonPool.__new__(pool_mod.LessonPool)
    import collections

    p._busy, p._tabs, p._heard, p._used, p._starting = collections.Counter(), collections.Counter(), {}, {}, set()
    with p.use(3, tab=True):
        assert not p.idle(3, pool_mod.TAB_IDLE_S)
        p._heard[3] -= 3600.0  # its tab has sent nothing for an hour
        assert not p.idle(3, pool_mod.TAB_IDLE_S)
        with p.use(3):  # a page's file being served
            assert not p.idle(3, pool_mod.TAB_IDLE_S)
    assert p.idle(3, pool_mod.TAB_IDLE_S)


def test_handshakes_and_lesson_starts_are_paced_per_address() -> None:
    from app.serve.admission import HANDSHAKE_BURST, LESSON_START_BURST, Paces

    for burst, rate in ((HANDSHAKE_BURST, 2.0), (LESSON_START_BURST, 0.1)):
        paces = Paces(rate, burst)
        allowed = sum(paces.allow("10.0.0.1") for _ in range(int(burst) + 20))
        assert allowed == int(burst)
        assert paces.allow("10.0.0.2")  # another address is not slowed


def uuid_of(tab: TabThread, label: str) -> str:
    """The uuid of the tab's widget whose label is ``label`` or starts with it and a unit ("speed [×]")."""
    return next(u for name, u in tab.tab.uuid.items() if name == label or name.startswith(label + " ["))


@contextlib.contextmanager
def own_tab(a: App) -> Iterator[tuple[TabThread, Any]]:
    """A scripted tab of its own session (not shared), its panel received: (tab, its session)."""
    before = set(a.sessions)
    with TabThread(ws_url(a)).start() as tab:
        tab.wait_for(panel_received, WAIT_S, "the panel")
        wait_for(lambda: set(a.sessions) - before, WAIT_S, "its session")
        (key,) = set(a.sessions) - before
        yield tab, a.sessions[key]


@pytest.mark.slow
def test_a_forged_value_is_snapped_to_its_sliders_step(app: App) -> None:
    with own_tab(app) as (tab, s):
        tab.send(update(uuid_of(tab, "speed"), value=0.5300001))
        wait_for(lambda: s.speed != 1.0, WAIT_S, "the speed")
        assert s.speed == 0.5  # step 0.1


@pytest.mark.slow
def test_malformed_uuids_and_oversized_arrays_are_refused_in_one_line(app: App, caplog: pytest.LogCaptureFixture) -> None:
    """A GuiUpdateMessage whose uuid is a list, a camera of 5,000 coordinates: refused as malformed (one bounded log
    line each, no traceback), and the tab's session goes on."""
    camera = dict(CAMERA_FIELDS, position=list(range(5000)))
    with caplog.at_level(logging.WARNING, logger="vpp-app"), own_tab(app) as (tab, s):
        for _ in range(3):
            tab.send(encode({"type": "GuiUpdateMessage", "uuid": ["x"], "updates": {"value": 1}}))
            tab.send(encode({"type": "ViewerCameraMessage", **camera}))
        tab.send(update(uuid_of(tab, "speed"), value=0.5))
        wait_for(lambda: s.speed == 0.5, WAIT_S, "the value sent after them")
        t0 = s.t
        tab.wait_for(lambda t: s.t > t0 + 0.2, WAIT_S, "the session to go on")
        assert tab.tab.closed is None
    lines = [r for r in caplog.records if "malformed" in r.getMessage()]
    assert 2 <= len(lines) <= guard.LOG_BURST
    assert all(r.exc_info is None and len(r.getMessage()) < 400 for r in caplog.records)


CAMERA_FIELDS = {
    "wxyz": [1.0, 0.0, 0.0, 0.0],
    "position": [1.0, 1.0, 1.0],
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 600,
    "image_width": 800,
    "look_at": [0.0, 0.0, 0.0],
    "up_direction": [0.0, 0.0, 1.0],
}


@pytest.mark.slow
def test_an_address_in_debt_waits_and_its_neighbour_does_not(app: App) -> None:
    """Past its CPU budget an address's messages wait, with a notice; another address's edits apply at once."""
    assert app.server is not None
    options = guard.options_of(app.server)
    assert options is not None
    with TabThread(ws_url(app)).start() as a, TabThread(ws_url(app), source="127.0.0.3").start() as b:
        for tab in (a, b):
            tab.wait_for(panel_received, WAIT_S, "the panel")
        wait_for(lambda: len(app.sessions) >= 2, WAIT_S, "two sessions")
        options.budgets.charge("127.0.0.1", options.budgets.rate * 4 + options.budgets.burst)  # 4 s of debt at its rate
        by_addr = {addr: cid for cid, addr in options.addresses.items()}
        sa, sb = app.sessions[by_addr["127.0.0.1"]], app.sessions[by_addr["127.0.0.3"]]
        a.send(update(uuid_of(a, "speed"), value=0.5))
        b.send(update(uuid_of(b, "speed"), value=0.5))
        wait_for(lambda: sb.speed == 0.5, WAIT_S, "the neighbour's edit")
        assert sa.speed == 1.0  # still waiting
        a.wait_for(lambda t: any(n[0] == "waiting" for n in t.notifications), WAIT_S, "the notice")
        wait_for(lambda: sa.speed == 0.5, WAIT_S, "the edit once the debt is paid")


# ----------------------------------------------------------------------------- issue 27, round 2: exports cost their sender
def test_the_csv_and_replay_buttons_are_costly_and_a_watchers() -> None:
    """Download CSV is marked COSTLY (one costly action a second per tab, its CPU charged) as Save replay is; a
    watcher may use both."""
    import viser

    from app.live.session import Session
    from app.page.panel import Panel
    from app.page.roles import Role, role_of

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        panel = Panel(server.gui, Session(), lambda *a: None, lambda *a: None)
        for button in (panel.csv, panel.replay):
            assert role_of(button) == Role.COSTLY | Role.WATCHER
    finally:
        server.stop()


def test_one_export_in_flight_per_address_and_none_within_its_cost_window() -> None:
    """app.page.replay.Exports: a second export of an address while one is in flight is refused (with a reason), so is
    one within the last one's cost window (its CPU time over EXPORT_SHARE, at least MIN_GAP_S); another address is not."""
    from app.page import replay

    gate = replay.Exports()
    assert gate.begin("10.0.0.1", "CSV") is None
    busy = gate.begin("10.0.0.1", "replay")
    assert busy is not None and "CSV" in busy
    assert gate.begin("10.0.0.2", "CSV") is None  # a neighbour is not held up
    gate.end("10.0.0.1", 0.5)  # 0.5 CPU-s: a window of 2 s at a quarter of a core
    later = gate.begin("10.0.0.1", "CSV")
    assert later is not None and "try again" in later
    gate._free_at["10.0.0.1"] = time.monotonic() - 1.0  # the window has passed
    assert gate.begin("10.0.0.1", "CSV") is None
    assert gate.refused == 2
    assert replay.MIN_GAP_S >= 1.0 and 0.5 / replay.EXPORT_SHARE == 2.0


def test_a_csv_click_goes_through_the_gate_and_is_the_state_at_the_click() -> None:
    """download_csv: a paused run's CSV is made once and served again; a second click of the same address within the
    cost window is refused with a notice and costs nothing (no CSV made, nothing sent)."""
    from app.live.costs import Payer, paying
    from app.live.session import Session
    from app.page import replay

    s = Session()
    s.advance(0.2)
    s.set_playing(False)
    sent: list[bytes] = []
    refusals: list[str] = []
    replay.EXPORTS._free_at.clear()
    with paying(Payer("10.9.0.1", lambda sec: None)):
        assert replay.download_csv(None, s, lambda name, data: sent.append(data), refusals.append)
        assert not replay.download_csv(None, s, lambda name, data: sent.append(data), refusals.append)
    with paying(Payer("10.9.0.2", lambda sec: None)):  # another computer: the same state, served from the cache
        assert replay.download_csv(None, s, lambda name, data: sent.append(data), refusals.append)
    assert len(sent) == 2 and sent[0] is sent[1] and s._csv.built == 1
    assert len(refusals) == 1 and "try again" in refusals[0]


def test_a_replay_is_built_once_per_recording_state_charged_to_its_payer_one_in_flight() -> None:
    """save_in_background: the replay of a paused run is built once and served again; its thread's CPU time is charged
    to the click's payer; while one is built, the same address's next click is refused."""
    import threading

    from app.live.costs import Payer, paying
    from app.live.session import Session
    from app.page import replay

    s = Session()
    s.advance(0.3)
    s.set_playing(False)
    paid: dict[str, float] = {}
    sent: list[bytes] = []
    refusals: list[str] = []
    replay.EXPORTS._free_at.clear()
    built = replay.REPLAYS.built

    def payer(addr: str) -> Payer:
        return Payer(addr, lambda sec: paid.__setitem__(addr, paid.get(addr, 0.0) + sec))

    def save(addr: str) -> threading.Thread | None:
        with paying(payer(addr)):
            return replay.save_in_background(s, lambda n, d: sent.append(d), refusals.append, client=None, refused=refusals.append)

    first = save("10.8.0.1")
    again = save("10.8.0.1")  # while the first is built (or within its cost window): refused
    assert first is not None and again is None and len(refusals) == 1
    first.join(30)
    second = save("10.8.0.2")  # another address, the same paused recording: served from the cache
    assert second is not None
    second.join(30)
    assert len(sent) == 2 and sent[0] is sent[1] and replay.REPLAYS.built == built + 1
    assert paid["10.8.0.1"] > paid.get("10.8.0.2", 0.0) and paid["10.8.0.1"] > 0.01  # the build, charged to who caused it
    assert replay.EXPORTS.in_flight() == 0


def test_a_sessions_cost_is_the_wall_time_its_ticks_take_not_only_their_cpu() -> None:
    """A tick that waits (for the interpreter's lock another thread holds, for a core another process has) costs the
    ticker its wall time: the fair share counts it, so that the ticks fit their period when the worker is contended
    and frames keep coming (slower runs) rather than stalling. A stand-in session that sleeps 20 ms per advance
    (no CPU) costs about 20 ms per period of real time."""
    import threading

    class Waits:
        def advance(self, dt: float) -> None:
            time.sleep(0.02)

    view = types.SimpleNamespace(session=Waits(), last_advance=time.perf_counter() - 1 / 30, publish=lambda fault: None)
    ticker = types.SimpleNamespace(period=1 / 30, shared_panels=None, cost={}, _debt={}, _debt_lock=threading.Lock())
    for _ in range(20):
        App._tick(ticker, "tab", view)  # type: ignore[arg-type]
    # COST_SMOOTHING's average of samples each >= 0.02 s / max(wall, period): well above what its CPU (~0) would give
    assert ticker.cost["tab"] > 0.2, ticker.cost
