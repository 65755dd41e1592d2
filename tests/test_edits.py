"""Issue 33 §1/§2: the tabs' edits share one bounded part of a worker (app.serve.guard.Edits, app.serve.budget).

The mechanisms, not timings: the latest value per widget is what a waiting queue dispatches, tabs take turns,
nothing is dispatched while the worker's edit share is in debt (and a waiting tab is told), the budgets scale with
what the worker gets, and what viser's tasks do for a message is metered step by step. Every wait is on an event.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import pytest

from app.serve import budget, guard
from app.serve.budget import Budgets, EditShare, WorkerShare


class FakeTab:
    """What the edit queue needs of a tab: ``run`` (dispatch now), ``tell``, ``drained``, ``queued_at``."""

    def __init__(self, name: str, log: list[tuple[str, Any]], cost: float = 0.0, share: EditShare | None = None) -> None:
        self.name, self.log, self.cost, self.share = name, log, cost, share
        self.drained = asyncio.Event()
        self.drained.set()
        self.queued_at = 0.0
        self.told: list[str] = []

    def run(self, message: Any) -> None:
        self.log.append((self.name, message))
        if self.share is not None:
            self.share.charge(self.cost)

    def tell(self, title: str, body: str) -> None:
        self.told.append(title)


def share(rate: float = 1.0, burst_s: float = 0.5) -> EditShare:
    return EditShare(share=1.0, gets=lambda: rate, burst_s=burst_s)


async def _until(cond: Any, what: str, timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.001)


def test_a_waiting_queue_dispatches_the_latest_value_of_each_widget_once() -> None:
    """While the share is in debt, a drag's values replace each other in the queue: once it is paid, one edit per
    widget is dispatched, the latest, in the order the widgets were first edited."""
    log: list[tuple[str, Any]] = []

    async def main() -> None:
        s = share(rate=1.0)
        edits = guard.Edits(s)
        s.charge(s.tokens() + 0.05)  # 50 ms of debt
        tab = FakeTab("a", log)
        for v in range(10):
            edits.put(tab, "k", ("k", v))  # type: ignore[arg-type]
            edits.put(tab, "ks", ("ks", v))  # type: ignore[arg-type]
        assert not tab.drained.is_set()
        await asyncio.sleep(0)
        assert log == []  # in debt: nothing dispatched
        await asyncio.wait_for(tab.drained.wait(), 20)
        assert log == [("a", ("k", 9)), ("a", ("ks", 9))]
        assert edits.coalesced == 18 and edits.dispatched == 2

    asyncio.run(main())


def test_tabs_take_turns_for_the_workers_edit_share() -> None:
    """One edit of each waiting tab at a time: a tab with six widgets to send does not go before a tab with one."""
    log: list[tuple[str, Any]] = []

    async def main() -> None:
        s = share(rate=1.0)
        edits = guard.Edits(s)
        s.charge(s.tokens() + 0.02)
        a, b = FakeTab("a", log), FakeTab("b", log)
        for w in range(6):
            edits.put(a, f"w{w}", w)  # type: ignore[arg-type]
        edits.put(b, "w0", 0)  # type: ignore[arg-type]
        await asyncio.wait_for(asyncio.gather(a.drained.wait(), b.drained.wait()), 20)
        assert [name for name, _ in log][:3] == ["a", "b", "a"]
        assert len(log) == 7

    asyncio.run(main())


def test_edits_stop_when_their_cost_puts_the_share_in_debt_and_a_waiting_tab_is_told(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each dispatched edit's cost is charged to the share; a pass stops at the first edit that finds it in debt, so
    the edits never take more than the share (plus one edit's cost), and a tab whose edit waits is told so."""
    monkeypatch.setattr(guard, "WAIT_NOTICE_S", 0.0)
    log: list[tuple[str, Any]] = []

    async def main() -> None:
        s = share(rate=0.01, burst_s=1.0)  # 10 ms of CPU a second, 10 ms at once
        edits = guard.Edits(s)
        tabs = [FakeTab(f"t{i}", log, cost=0.004, share=s) for i in range(5)]
        for tab in tabs:
            for w in range(3):
                edits.put(tab, f"w{w}", w)  # type: ignore[arg-type]
        await _until(lambda: edits.passes_waited >= 1, "a pass that finds the share in debt")
        first = len(log)
        assert first <= 3  # 10 ms of tokens, 4 ms an edit: the third finds it in debt
        assert {name for name, _ in log} <= {"t0", "t1", "t2"}  # in turn
        assert any("waiting" in t.told for t in tabs)
        assert s.charged == pytest.approx(0.004 * first)

    asyncio.run(main())


def test_the_edit_share_and_the_address_budgets_scale_with_what_the_worker_gets() -> None:
    gets = [1.0]
    s = EditShare(share=0.25, gets=lambda: gets[0])
    b = Budgets(scale=lambda: gets[0])
    assert s.rate() == pytest.approx(0.25) and b.rate == pytest.approx(budget.CPU_RATE) and b.burst == pytest.approx(budget.CPU_BURST)
    gets[0] = 0.4
    assert (
        s.rate() == pytest.approx(0.1)
        and b.rate == pytest.approx(0.4 * budget.CPU_RATE)
        and b.burst == pytest.approx(0.4 * budget.CPU_BURST)
    )
    assert Budgets(rate=1.0, burst=1.0).rate == 1.0  # no scale: as given


def test_the_edit_share_takes_no_more_than_the_ticker_leaves_and_never_less_than_its_floor() -> None:
    """The simulation comes first: with the ticker's room (its budget less what its sessions need) below the share,
    the edits get that room; with none left (a worker of 16 tabs), the floor; with plenty, the share."""
    room = [1.0]
    s = EditShare(share=0.25, gets=lambda: 0.8, room=lambda: room[0], floor=0.05)
    assert s.rate() == pytest.approx(0.25 * 0.8)
    room[0] = 0.1
    assert s.rate() == pytest.approx(0.1 * 0.8)
    room[0] = -0.4  # the sessions need more than the ticker's budget
    assert s.rate() == pytest.approx(0.05 * 0.8)
    s.charge(s.tokens() + 0.004)  # in debt: it is paid at the floor's rate
    assert s.wait() == pytest.approx(0.004 / (0.05 * 0.8), rel=0.05)


def test_the_worker_share_is_its_threads_time_on_a_cpu_over_that_plus_their_wait_for_one() -> None:
    """WorkerShare from the kernel's schedstat figures (here given): 1 on a quiet machine, about a half when the
    threads waited for a CPU as long as they ran; floored; an idle interval changes nothing."""
    seen = iter([(0.0, 0.0), (0.5, 0.5), (1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (1.0 + 1e-3, 1.0 + 1.0)])
    w = WorkerShare(every=0.0, read=lambda: next(seen))
    assert w() == pytest.approx(0.75)  # 1 smoothed with a sample of 0.5
    assert w() == pytest.approx(0.625)
    assert w() == pytest.approx(0.625)  # idle: no new figure
    w()
    assert w() == budget.SHARE_FLOOR or w.value >= budget.SHARE_FLOOR


def test_what_viser_does_for_a_message_is_metered_step_by_step() -> None:
    """guard.metered: a coroutine's own CPU is charged, not what another task does while it waits."""
    charged: list[float] = []

    def burn(seconds: float) -> None:
        t0 = time.thread_time()
        while time.thread_time() - t0 < seconds:
            pass

    async def handler(gate: asyncio.Event) -> None:
        burn(0.01)
        await gate.wait()
        burn(0.01)

    async def other(gate: asyncio.Event) -> None:
        burn(0.2)
        gate.set()

    async def main() -> None:
        gate = asyncio.Event()
        task = asyncio.get_running_loop().create_task(guard.metered(handler(gate), charged.append))
        await asyncio.sleep(0)
        await other(gate)
        await task

    asyncio.run(main())
    assert 0.02 <= sum(charged) < 0.1


def test_tasks_made_while_a_tab_message_is_dispatched_are_charged_to_it() -> None:
    """The loop's task factory (installed by the guard) meters a task made while a tab's message is dispatched."""
    charged: list[float] = []

    async def handler() -> None:
        t0 = time.thread_time()
        while time.thread_time() - t0 < 0.01:
            pass

    async def main() -> None:
        loop = asyncio.get_running_loop()
        guard._meter_tasks(loop)
        token = guard._meter.set(charged.append)
        try:
            task = loop.create_task(handler())
        finally:
            guard._meter.reset(token)
        await task
        plain = loop.create_task(handler())
        await plain

    asyncio.run(main())
    assert 0.01 <= sum(charged) < 0.05  # the first task only


def test_a_callback_pays_for_itself_and_for_what_it_hands_on_not_for_a_thread_that_started_meanwhile() -> None:
    """A callback job run for a tab (guard._charged) is charged its own CPU time, and a thread it starts that takes
    its payer along (app.live.costs.charged) charges its own; a thread that merely started while the callback ran (in a
    test, a scripted client; in a worker, anybody's) is charged to nobody, however long it runs. Counted as the tab's,
    such threads once kept the worker's edit share in debt for a minute."""
    import threading

    from app.live import costs

    opts = guard.Options()
    opts.addresses[7] = "10.0.0.7"
    charged: list[float] = []
    opts.charge = lambda _client, seconds: charged.append(seconds)
    stop, running, handed_done = threading.Event(), threading.Event(), threading.Event()

    def spin(seconds: float) -> None:
        t0 = time.thread_time()
        while time.thread_time() - t0 < seconds:
            pass

    def stranger() -> None:
        running.set()
        while not stop.is_set():
            spin(0.001)

    def handed() -> None:
        spin(0.05)
        handed_done.set()

    def callback() -> None:
        threading.Thread(target=stranger, daemon=True).start()  # started meanwhile, charges nobody
        threading.Thread(target=costs.charged, args=(costs.payer(), handed), daemon=True).start()  # handed on
        running.wait(20)
        spin(0.02)

    token = guard._sender.set(7)
    try:
        job = guard._charged(callback, lambda: opts)
    finally:
        guard._sender.reset(token)
    job()
    assert handed_done.wait(20)
    time.sleep(0.3)  # the stranger spins on; a tracker of the callback's new threads would charge it meanwhile
    stop.set()
    assert 0.07 <= sum(charged) < 0.15, charged  # the callback's 20 ms and the handed-on 50 ms, not the stranger's
    assert opts.budgets.charged["10.0.0.7"] == pytest.approx(sum(charged))  # the same, to its address's budget


def test_a_camera_moves_callbacks_are_charged_to_its_tab_and_not_to_the_class_edit_share() -> None:
    """The callbacks a camera move submits (its tab's label laid out anew) are the tab's, not edit work: charged to
    the tab's session and address, never to the worker's edit share; an edit's callbacks go to both."""
    opts = guard.Options()
    opts.addresses[7] = "10.0.0.7"
    charged: list[float] = []
    opts.charge = lambda _client, seconds: charged.append(seconds)

    def callback() -> None:
        t0 = time.thread_time()
        while time.thread_time() - t0 < 0.02:
            pass

    jobs = []
    for edit in (False, True):
        tokens = guard._sender.set(7), guard._editing.set(edit)
        try:
            jobs.append(guard._charged(callback, lambda: opts))
        finally:
            guard._editing.reset(tokens[1])
            guard._sender.reset(tokens[0])
    jobs[0]()  # a camera move's
    assert sum(charged) >= 0.02 and opts.edits.share.charged == 0.0
    jobs[1]()  # an edit's
    assert opts.edits.share.charged >= 0.02


# ----------------------------------------------------------------------------- §2: off the worker's interpreter
def test_offloaded_work_runs_in_a_child_at_a_lower_priority_and_its_payer_is_charged_outside() -> None:
    """app.live.offload.call: once a child is ready, the work runs there (another pid, niced), an exception comes
    back as itself, and the child's CPU goes to the payer's ``outside`` charge, not to its interpreter's ``charge``."""
    import os

    from app.live import costs, offload
    from testkit.scripted import wait_for

    offload.start()
    wait_for(lambda: offload._ready > 0, 180, "a child to be ready")
    here = os.getpriority(os.PRIO_PROCESS, 0)
    assert offload.call(os.getpid) != os.getpid()
    assert offload.call(os.getpriority, os.PRIO_PROCESS, 0) == min(here + offload.NICE, 19)
    with pytest.raises(ValueError, match="invalid literal"):
        offload.call(int, "not a number")
    inside: list[float] = []
    outside: list[float] = []
    payer = costs.Payer("10.0.0.9", inside.append, outside.append)
    spent = costs.charged(payer, lambda: offload.call(sum, range(3_000_000)))
    assert sum(outside) > 0.0 and sum(inside) < sum(outside)  # the child's CPU, not this thread's
    assert spent >= sum(outside)  # what an export's cost window counts


def test_checks_and_csvs_are_made_in_a_child_once_it_is_ready() -> None:
    """The readout's stability check and a CSV go through app.live.offload (the figures and the text are the same)."""
    from app.live import checks, offload
    from app.live.session import Session
    from testkit.scripted import wait_for

    offload.start()
    wait_for(lambda: offload._ready > 0, 180, "a child to be ready")
    s = Session()
    s.advance(0.2)
    s.set_playing(False)
    before = offload.calls
    text = s.csv()
    key = checks.key_of("vpp", "paper", s.gains, s.performance, 1000.0)
    assert checks.check(key) == checks.check_here(key)
    assert offload.calls == before + 2
    assert text == s.lane.ring.csv(s.lane.label, None)


# ----------------------------------------------------------------------------- the waste cut, in a running app
@pytest.mark.slow
def test_a_tabs_camera_moves_are_coalesced_and_its_own_widgets_are_not_echoed() -> None:
    """A burst of camera moves reaches viser as the first and the latest (at most one per CAMERA_EVERY_S) and costs
    the worker's edit share nothing; a value a tab sends for its own widget is applied without viser's echo to the
    "other tabs" of that tab's GUI."""
    from app.page.panel import SPEED
    from app.serve.server import App
    from testkit.scripted import CAMERA, TabThread, encode, free_port, update, wait_for
    from viewer import viser_private as vp

    app = App(port=free_port()).start()
    try:
        assert app.server is not None
        options = guard.options_of(app.server)
        assert options is not None
        with TabThread(f"ws://127.0.0.1:{app.server.get_port()}").start() as tab:
            tab.wait_for(lambda t: SPEED in t.uuid and len(t.sim) >= 1, 60, "the panel")
            before, t0, charged = options.cameras, time.monotonic(), options.edits.share.charged
            cam = CAMERA.as_serializable_dict()
            last = (1.5, -1.1, 1.3)
            tab.send(*[encode({**cam, "position": (1.5, -1.1, 1.1 + 0.001 * i)}) for i in range(40)], encode({**cam, "position": last}))
            client = next(iter(app.server.get_clients().values()))
            wait_for(lambda: tuple(round(float(v), 6) for v in client.camera.position) == last, 20, "the latest camera")
            assert options.cameras - before <= 2 + (time.monotonic() - t0) / guard.CAMERA_EVERY_S
            # a tab's camera is its own: what its moves cost (decoding, dispatch) takes nothing of the class's edit share
            assert options.edits.share.charged == charged
            tab.send(update(tab.tab.uuid[SPEED], value=0.5))
            wait_for(lambda: next(iter(app.sessions.values())).speed == 0.5, 20, "the edit")
            handle = vp.gui_input_handle(client.gui, tab.tab.uuid[SPEED])
            assert vp.widget_state(handle).sync_cb is None
    finally:
        app.stop()
