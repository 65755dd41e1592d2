"""What a tab may send, and how fast: the message layer between a tab's websocket and viser's callbacks.

viser dispatches every message a tab sends: any property of any widget
(``{"update_cb": ...}`` as well as ``{"value": ...}``), any value type (a
failed cast logs a traceback that quotes the value), as fast as the socket
delivers. The guard replaces viser's per-connection read loop (through
app.serve.viser_hooks, which says why) for the servers the app registers, and
lets through only what the tab's own widgets can send:

- a message is at most MAX_MESSAGE_BYTES long (websockets closes the sender's
  connection past it; the page never sends more than a few kB);
- a tab reads at most RATE messages a second (bursts of BURST): past it the
  guard stops reading its socket, so the sender waits and nobody else does;
- a widget update is ``{"value": v}`` for a widget of this tab (or, shared,
  of the server) that is visible and enabled, with ``v`` of the widget's own
  type: a finite number in the widget's bounds, one of a dropdown's options,
  a short string, a tuple of the right length, ``True`` for a click (one
  of the options for a button group);
- updates of one widget (and gizmo moves) are coalesced: at most one per COALESCE_S is dispatched, the latest
  value always arrives; camera moves at most one per CAMERA_EVERY_S (the camera is the tab's own: the server reads
  only its shape), checked when dispatched;
- a button is clicked at most once per CLICK_EVERY_S; more clicks are dropped;
- the costly widgets (marked ``Role.COSTLY`` where they are made, app.page.roles:
  a new robot, a comparison, a scenario, a replay, a new task) take at most one change per COSTLY_EVERY_S from a tab,
  all of them together, as a person makes them (the others wait their turn:
  the latest value of each widget, one click of each button); the CPU their callbacks take is charged to the tab that
  sent them (``charge``), so the fair share (app.serve.server) slows the sender;
- (what a value and a message may be is app.serve.values')
- a number is snapped to its widget's step (a forged value between two steps is the step's value: what a
  value costs to derive is then remembered by the values a slider can show);
- a message's fields have the shapes viser's types give them (a uuid is a string, a position three finite
  numbers...): anything else is refused as malformed, like a message that does not decode;
- what a tab's callbacks cost in CPU time, and the threads they start (each charges itself), is charged to its address
  (app.serve.budget), and so is the event loop's own work on each of its messages (decoding, these checks, the
  dispatch); while that address is in debt its messages wait (the sender waits, with a notice);
- a read-only tab (``read_only``: a watcher of a shared demonstrator) may only
  move its camera and use the widgets marked ``Role.WATCHER``; anything else is refused, with a
  notification to that tab only;
- anything else is refused: a bounded log line (LOG_BURST per tab, then
  one per LOG_EVERY_S) and, for a widget value, a notification in the tab.

Edits share one bounded part of the worker (:class:`Edits`): every edit a tab sends (a widget value, a click, a
gizmo move; not its camera) is queued, the latest value per widget, and dispatched in turns, one edit of each tab
that has one at a time, while the worker's edit share (app.serve.budget.EditShare: a fraction of what the worker
gets) has CPU left; what the edits cause — the loop's decoding and checks, viser's handling of the message (its
casts and GUI echoes, measured step by step: :func:`metered`), the callbacks and the threads they start — is
charged to it (a camera move's cost, to its tab's session and address only: :func:`is_edit`). When the class wants
more, the edits wait (the latest value of each widget still arrives), a tab whose edit has waited WAIT_NOTICE_S is
told, and a tab with edits waiting is not read further until they are dispatched; the ticker never waits on any of
it.
"""

from __future__ import annotations

import asyncio
import collections
import contextvars
import functools
import logging
import math
import threading
import time
import warnings
from collections.abc import Callable, Coroutine, Generator
from typing import Any

import viser

from app.live import costs
from app.page.roles import Role, role_of
from app.serve import viser_hooks as vp
from app.serve.budget import MAX_WAIT_S, WORKER_SHARE, Budgets, EditShare
from app.serve.limits import Bucket
from app.serve.values import check_value, malformed, short, snapped
from app.serve.workers import CLIENT_HEADER

MAX_MESSAGE_BYTES = 64 * 1024
RATE = 200.0
"""Messages a tab may send per second, sustained [1/s]."""
BURST = 400.0
COALESCE_S = 1.0 / 30.0
"""Shortest interval between two dispatched updates of one widget (one frame of the default rate) [s]."""
CLICK_EVERY_S = 0.2
"""Shortest interval between two accepted clicks of one button [s]."""
LOG_BURST, LOG_EVERY_S = 5, 10.0
NOTIFY_EVERY_S = 1.0
COSTLY_EVERY_S = 1.0
"""Shortest interval between two dispatched changes of one costly widget from one tab [s]."""
WAIT_NOTICE_S = 0.5
"""A tab whose edit has waited this long for the worker's edit share is told so [s]."""
PASS_EVERY_S = 0.01
"""Shortest interval between two passes of the edit queue while edits wait (their costs come in meanwhile) [s]."""

ALLOWED = vp.CLIENT_MESSAGES
"""Message types a tab of the app may send (the app asks for no renders, uploads or local storage)."""
COALESCED = (vp.ViewerCameraMessage, vp.TransformControlsUpdateMessage)
CAMERA_EVERY_S = 0.5
"""Shortest interval between two dispatched camera moves of one tab [s]: a tab's camera is its own (the browser moves
it), the server reads only its shape (a phone's portrait); a watcher's 30 Hz orbit costs the shared run a decode."""

log = logging.getLogger("vpp-app")

# viser warns with the whole value when a decoded field does not match its annotation (a camera of 5,000
# coordinates: a 25 kB line per message); the guard refuses such a message in one bounded line (malformed).
warnings.filterwarnings("ignore", message=r"\[viser\] .* does not match annotation", category=UserWarning)

Charge = Callable[[int, float], None]
"""(client id, CPU seconds) -> None: what a tab's callbacks cost."""


class Options:
    """How one server's tabs are guarded beyond the common rules; ``budgets``: what each address may cost
    (app.serve.budget), ``addresses``: client id -> its address, while its tab is open."""

    def __init__(
        self, read_only: Callable[[int], bool] | None = None, charge: Charge | None = None, room: Callable[[], float] | None = None
    ) -> None:
        self.read_only, self.charge = read_only, charge
        self.budgets = Budgets(scale=WORKER_SHARE)
        self.addresses: dict[int, str] = {}
        self.edits = Edits(EditShare() if room is None else EditShare(room=room))
        self.cameras = 0  # camera moves dispatched (a figure for tests and benchmarks)

    def account(self, client_id: int, seconds: float, edit: bool = True) -> None:
        """``seconds`` of this worker's interpreter a tab caused: to its session's fair share (``charge``), to its
        address's budget and (``edit``: for an accepted message, not a refused one) to the worker's edit share."""
        if self.charge is not None:
            self.charge(client_id, seconds)
        if edit:
            self.edits.share.charge(seconds)
        self.outside(client_id, seconds)

    def outside(self, client_id: int, seconds: float) -> None:
        """``seconds`` of CPU a tab caused outside this worker's interpreter (a build in a process of its own,
        app.live.offload): to its address's budget only."""
        addr = self.addresses.get(client_id)
        if addr is not None:
            self.budgets.charge(addr, seconds)


def is_edit(message: vp.Message) -> bool:
    """Whether what ``message`` costs is edit work (the worker's edit share, :class:`Edits`): everything but a camera
    move. Charged to the share (its decoding, its dispatch and the camera callbacks it runs: the tab's label laid out
    anew), a class of watchers orbiting at 30 Hz kept it in debt, and the edits it holds back (the teacher's push)
    waited for a pass that never came: a minute, in a test, beside eight such watchers."""
    return not isinstance(message, vp.ViewerCameraMessage)


class Edits:
    """One worker's queue of edits: the latest per (tab, widget), dispatched in turns while ``share`` has CPU left."""

    def __init__(self, share: EditShare) -> None:
        self.share = share
        self.pending: dict[Tab, collections.OrderedDict[str, vp.Message]] = {}  # tab -> widget key -> its latest edit
        self.turns: collections.deque[Tab] = collections.deque()  # tabs with edits waiting, in turn
        self._scheduled: asyncio.Handle | asyncio.TimerHandle | None = None
        self.dispatched = 0  # edits dispatched (figures for tests and benchmarks)
        self.coalesced = 0  # edits replaced by a newer value of the same widget before their turn
        self.passes_waited = 0  # passes stopped by the share's debt

    def put(self, tab: Tab, key: str, message: vp.Message) -> None:
        """Queue ``message`` (the newest edit of ``key`` from ``tab``: it replaces an older one still waiting)."""
        queue = self.pending.get(tab)
        if queue is None:
            queue = self.pending[tab] = collections.OrderedDict()
            self.turns.append(tab)
            tab.queued_at = time.monotonic()
            tab.drained.clear()
        if key in queue:
            self.coalesced += 1
        queue[key] = message  # a replaced value keeps its place in the tab's order
        if self._scheduled is None:
            self._scheduled = asyncio.get_running_loop().call_soon(self._pass)

    def waiting(self, tab: Tab) -> bool:
        return tab in self.pending

    def drop(self, tab: Tab) -> None:
        """A tab that closed: its waiting edits are forgotten."""
        if self.pending.pop(tab, None) is not None:
            self.turns = collections.deque(t for t in self.turns if t is not tab)
        tab.drained.set()

    def _pass(self) -> None:
        """Dispatch edits in turns (one per tab with edits waiting, then again) while the share has CPU left; the
        costs of what they cause come in as it runs, so a pass stops at the first edit that finds it in debt."""
        self._scheduled = None
        try:
            while self.turns:
                if self.share.tokens() <= 0.0:
                    self.passes_waited += 1
                    self._notice()
                    break
                tab = self.turns.popleft()
                queue = self.pending[tab]
                _key, message = queue.popitem(last=False)
                if queue:
                    self.turns.append(tab)
                else:
                    del self.pending[tab]
                    tab.drained.set()
                self.dispatched += 1
                try:
                    tab.run(message)
                except Exception as exc:  # one tab's edit must never stop the others'
                    log.warning("tab %s: an edit failed to dispatch: %s: %s", getattr(tab, "client_id", "?"), type(exc).__name__, exc)
        finally:
            if self.turns and self._scheduled is None:
                self._scheduled = asyncio.get_running_loop().call_later(max(PASS_EVERY_S, self.share.wait()), self._pass)

    def _notice(self) -> None:
        """Tell each tab whose edits have waited WAIT_NOTICE_S (at most once a NOTIFY_EVERY_S: Tab.tell)."""
        now = time.monotonic()
        for tab in list(self.turns):
            if now - tab.queued_at >= WAIT_NOTICE_S:
                try:
                    tab.tell("waiting", "the class's changes share a part of the server, and it is busy: yours take effect in a moment")
                except Exception:  # a tab that closed meanwhile
                    pass


_servers: dict[viser.ViserServer, Options] = {}
_lock = threading.Lock()
_sender: contextvars.ContextVar[int | None] = contextvars.ContextVar("vpp_guard_sender", default=None)
"""The client id of the tab whose message is being dispatched (viser's tasks copy it to the callbacks they submit)."""
_meter: contextvars.ContextVar[Callable[[float], None] | None] = contextvars.ContextVar("vpp_guard_meter", default=None)
"""Where the CPU of the tasks made while a message is dispatched goes (:func:`metered`; None: nowhere)."""
_editing: contextvars.ContextVar[bool] = contextvars.ContextVar("vpp_guard_editing", default=True)
"""Whether the message being dispatched is an edit (:func:`is_edit`): the callbacks it submits are edit work, charged to
the worker's edit share as well as to the tab (a camera move's callbacks, its tab's label laid out anew, are not)."""


class _Metered(Coroutine[Any, Any, Any]):
    """A coroutine whose every step (each ``send``/``throw``) has its CPU time passed to ``charge``: what it does, not
    what other tasks do while it waits."""

    def __init__(self, coro: Coroutine[Any, Any, Any], charge: Callable[[float], None]) -> None:
        self._coro, self._charge = coro, charge

    def send(self, value: Any) -> Any:
        t0 = time.thread_time()
        try:
            return self._coro.send(value)
        finally:
            self._charge(time.thread_time() - t0)

    def throw(self, *exc: Any) -> Any:
        t0 = time.thread_time()
        try:
            return self._coro.throw(*exc)
        finally:
            self._charge(time.thread_time() - t0)

    def close(self) -> None:
        self._coro.close()

    def __await__(self) -> Generator[Any, None, Any]:
        return self._coro.__await__()


def metered(coro: Coroutine[Any, Any, Any], charge: Callable[[float], None]) -> Coroutine[Any, Any, Any]:
    """``coro``, its CPU time charged step by step."""
    return _Metered(coro, charge)


def _task_factory(loop: asyncio.AbstractEventLoop, coro: Any, **kwargs: Any) -> asyncio.Task[Any]:
    """The loop's tasks: one made while a tab's message is dispatched (viser's handling of it) is metered."""
    charge = _meter.get()
    return asyncio.Task(coro if charge is None else metered(coro, charge), loop=loop, **kwargs)


def _meter_tasks(loop: asyncio.AbstractEventLoop) -> None:
    """Install the metering task factory on ``loop`` (once; a loop with a factory of its own keeps it)."""
    if loop.get_task_factory() is None:
        loop.set_task_factory(_task_factory)


def guard(
    server: viser.ViserServer,
    read_only: Callable[[int], bool] | None = None,
    charge: Charge | None = None,
    room: Callable[[], float] | None = None,
) -> None:
    """Put ``server``'s tabs under the guard (from their next connection on); ``read_only(client_id)`` says which tabs
    may only watch, ``charge(client_id, seconds)`` receives the CPU time of each callback a tab's message ran,
    ``room()`` the share of the worker its ticker leaves for the edits (app.serve.budget.EditShare)."""
    with _lock:
        vp.replace_message_consumer(_guarded_consumer)
        known = server in _servers
        _servers[server] = Options(read_only, charge, room)
    if not known:
        vp.wrap_callbacks(server, lambda fn: _charged(fn, lambda: _servers.get(server)))


def options_of(server: viser.ViserServer) -> Options | None:
    """How ``server``'s tabs are guarded (None: not guarded)."""
    with _lock:
        return _servers.get(server)


def unguard(server: viser.ViserServer) -> None:
    with _lock:
        _servers.pop(server, None)


def _charged(fn: vp.Job, options: Callable[[], Options | None]) -> vp.Job:
    """``fn`` (a callback job viser submits to its threads), its CPU time charged to the tab that caused it, if any.
    Work it hands to another thread takes the payer along and charges itself (app.live.costs.charged): a thread is
    never charged for having started while this callback ran. The process's other threads start at any time (a
    class's tabs, a test's scripted clients): counted as this tab's, their CPU kept the edit share in debt."""
    sender, edit = _sender.get(), _editing.get()
    if sender is None:
        return fn

    def run() -> object:
        t0 = time.thread_time()
        opts0 = options()
        addr = None if opts0 is None else opts0.addresses.get(sender, f"tab {sender}")
        payer = None
        if opts0 is not None and addr is not None:
            payer = costs.Payer(addr, functools.partial(opts0.account, sender, edit=edit), functools.partial(opts0.outside, sender))
        try:
            with costs.paying(payer):  # work it hands to another thread (a check, a replay) is paid by this tab's address
                return fn()
        finally:
            try:
                opts = options()
                if opts is not None:
                    opts.account(sender, time.thread_time() - t0, edit=edit)
            except Exception:  # a charge must never break a callback
                pass

    return run


class Tab:
    """The guard of one connection: what it has sent, what waits to be dispatched."""

    def __init__(
        self, server: viser.ViserServer, client_id: int, dispatch: Callable[[vp.Message], None], options: Options | None = None
    ) -> None:
        self.server, self.client_id, self.dispatch = server, client_id, dispatch
        self.options = options or Options()
        self.addr = address(server, client_id)
        self.options.addresses[client_id] = self.addr
        self.bucket = Bucket(RATE, BURST)
        self.last: dict[str, float] = {}  # key -> monotonic time of the last dispatch
        self.pending: dict[str, vp.Message] = {}  # key -> newest message not yet dispatched
        self.costly: dict[str, vp.Message] = {}  # costly widget (or button) -> its newest change not yet dispatched, in order
        self.timers: dict[str, asyncio.TimerHandle] = {}
        self.logged, self.log_t, self.notify_t = 0, 0.0, 0.0
        self.refused = 0
        self.accepted = False  # the message being taken was accepted (its loop work is edit work), not refused
        self.echoless: set[str] = set()  # uuids of this tab's own widgets whose echo is dropped (vp.drop_echo)
        self.drained = asyncio.Event()  # set while none of this tab's edits waits in the worker's queue
        self.drained.set()
        self.queued_at = 0.0  # monotonic time its waiting edits were first queued

    def run(self, message: vp.Message) -> None:
        """Dispatch ``message`` to viser now; what the loop spends on it, there and in the tasks viser makes for it
        (:func:`metered`), is charged to this tab (and, for an edit, to the worker's edit share: a camera move is the
        tab's own view, not an edit)."""
        edit = is_edit(message)
        account = functools.partial(self.options.account, self.client_id, edit=edit)
        t0 = time.thread_time()
        token, sender = _meter.set(account), _sender.set(self.client_id)  # a queued edit runs in the queue's context
        editing = _editing.set(edit)
        try:
            self.dispatch(message)
        finally:
            _editing.reset(editing)
            _sender.reset(sender)
            _meter.reset(token)
            account(time.thread_time() - t0)

    def send(self, key: str, message: vp.Message) -> None:
        """An accepted message: a camera move is dispatched now, an edit is queued for the worker's edit share."""
        self.accepted = True
        if isinstance(message, vp.ViewerCameraMessage):
            shape = malformed(message)
            if shape is not None:
                return self.refuse(f"a malformed message ({shape[:120]})")
            self.options.cameras += 1
            self.run(message)
        else:
            self.options.edits.put(self, key, message)

    # ------------------------------------------------------------------ refusals
    def refuse(self, why: str, notify: bool = False, title: str = "value refused") -> None:
        self.refused += 1
        now = time.monotonic()
        if self.logged < LOG_BURST or now - self.log_t >= LOG_EVERY_S:
            self.logged += 1
            self.log_t = now
            log.warning("tab %s: refused %s (%d refused so far)", self.client_id, why[:200], self.refused)
        if notify and now - self.notify_t >= NOTIFY_EVERY_S:
            self.notify_t = now
            client = vp.connected_client(self.server, self.client_id)
            if client is not None:
                client.add_notification(title, why[:200], auto_close_seconds=8.0, color="red")

    # ------------------------------------------------------------------ checks
    def tell(self, title: str, body: str) -> None:
        """A notification to this tab (at most one per NOTIFY_EVERY_S, with the refusals')."""
        now = time.monotonic()
        if now - self.notify_t >= NOTIFY_EVERY_S:
            self.notify_t = now
            client = vp.connected_client(self.server, self.client_id)
            if client is not None:
                client.add_notification(title, body[:200], auto_close_seconds=8.0, color="yellow")

    def owed(self) -> float:
        """Seconds this tab's address must wait before its next message is taken (its CPU budget is spent)."""
        return min(self.options.budgets.wait(self.addr), MAX_WAIT_S)

    def _handle(self, uuid: str) -> vp.InputHandle | None:
        if not isinstance(uuid, str):
            return None
        client = vp.connected_client(self.server, self.client_id)
        handle = None if client is None else vp.gui_input_handle(client.gui, uuid)
        if handle is not None:
            if uuid not in self.echoless:  # the tab's own widget: nobody to echo its values to
                self.echoless.add(uuid)
                vp.drop_echo(handle)
            return handle
        return vp.gui_input_handle(self.server.gui, uuid)

    def read_only(self) -> bool:
        ro = self.options.read_only
        return ro is not None and ro(self.client_id)

    def take(self, message: vp.Message) -> None:
        """Dispatch, coalesce, or refuse one decoded message."""
        self.accepted = False
        if isinstance(message, vp.ViewerCameraMessage):  # the tab's own view: its shape checked when it is dispatched
            return self._coalesce("camera", message, every=CAMERA_EVERY_S)
        if not isinstance(message, ALLOWED):
            return self.refuse(f"a {type(message).__name__} (the app takes none)")
        shape = malformed(message)
        if shape is not None:
            return self.refuse(f"a malformed message ({shape[:120]})")
        if not isinstance(message, vp.ViewerCameraMessage) and self.read_only():
            handle = self._handle(message.uuid) if isinstance(message, vp.GuiUpdateMessage) else None
            if handle is None or Role.WATCHER not in role_of(handle):
                label = None if handle is None else vp.widget_state(handle).props.label
                why = f"{label or type(message).__name__}: this tab watches; the teacher's tab drives this shared demonstrator"
                self._undo(handle)
                return self.refuse(why, notify=True, title="watching")
        if isinstance(message, vp.GuiUpdateMessage):
            updates = message.updates
            if not isinstance(updates, dict) or list(updates) != ["value"]:
                keys = list(updates) if isinstance(updates, dict) else updates
                return self.refuse(f"an update of {short(keys)} (a tab sets only values)")
            handle = self._handle(message.uuid)
            if handle is None:
                return self.refuse(f"an update of unknown widget {short(message.uuid)}")
            refusal = check_value(handle, updates["value"])
            if refusal is not None:
                self._undo(handle)
                return self.refuse(refusal, notify=True)
            state = vp.widget_state(handle)
            if not state.is_button:
                message.updates = {"value": snapped(handle, updates["value"])}
            if Role.COSTLY in role_of(handle):
                return self._costly(f"costly:{message.uuid}" + (f":{message.updates['value']}" if state.is_button else ""), message)
            if state.is_button:
                return self._click(message)
            return self._coalesce(f"gui:{message.uuid}", message)
        if isinstance(message, COALESCED):
            return self._coalesce(f"{type(message).__name__}:{getattr(message, 'uuid', '')}", message)
        self.send(f"{type(message).__name__}:{getattr(message, 'uuid', '')}", message)

    def _undo(self, handle: vp.InputHandle | None) -> None:
        """The tab's box back to the widget's value (a refused edit shows what was typed until the server says otherwise)."""
        if handle is not None and not vp.widget_state(handle).is_button:
            try:
                vp.resend_value(handle)
            except Exception:  # a widget removed meanwhile: nothing to undo
                pass

    def _click(self, message: vp.GuiUpdateMessage, every: float = CLICK_EVERY_S) -> None:
        self.accepted = True
        now = time.monotonic()
        key = f"click:{message.uuid}:{message.updates['value']}"  # each button of a group is a button
        if now - self.last.get(key, -math.inf) < every:
            self.refused += 1  # a click too soon after the last: dropped (a person cannot click this fast)
            return
        self.last[key] = now
        self.send(key, message)

    def _coalesce(self, key: str, message: vp.Message, every: float = COALESCE_S) -> None:
        self.accepted = True
        now = time.monotonic()
        wait = self.last.get(key, -math.inf) + every - now
        if wait <= 0.0 and key not in self.pending:
            self.last[key] = now
            self.send(key, message)
            return
        self.pending[key] = message
        if key not in self.timers:
            self.timers[key] = asyncio.get_running_loop().call_later(max(wait, 0.0), self._flush, key)

    def _costly(self, key: str, message: vp.Message) -> None:
        """One costly change per COSTLY_EVERY_S from this tab, over all costly widgets: the others wait in order (the
        latest value of each widget, one click of each button)."""
        self.accepted = True
        now = time.monotonic()
        wait = self.last.get("costly", -math.inf) + COSTLY_EVERY_S - now
        if wait <= 0.0 and not self.costly:
            self.last["costly"] = now
            self.send(key, message)
            return
        self.costly[key] = message
        if "costly" not in self.timers:
            self.timers["costly"] = asyncio.get_running_loop().call_later(max(wait, 0.0), self._flush_costly)

    def _flush_costly(self) -> None:
        self.timers.pop("costly", None)
        if not self.costly:
            return
        key = next(iter(self.costly))
        message = self.costly.pop(key)
        self.last["costly"] = time.monotonic()
        self.send(key, message)
        if self.costly:
            self.timers["costly"] = asyncio.get_running_loop().call_later(COSTLY_EVERY_S, self._flush_costly)

    def _flush(self, key: str) -> None:
        self.timers.pop(key, None)
        message = self.pending.pop(key, None)
        if message is not None:
            self.last[key] = time.monotonic()
            self.send(key, message)

    def close(self) -> None:
        self.options.edits.drop(self)
        self.options.addresses.pop(self.client_id, None)
        for timer in self.timers.values():
            timer.cancel()
        self.timers.clear()
        self.pending.clear()
        self.costly.clear()


def _owner(websocket: vp.Connection) -> tuple[viser.ViserServer, int, Options] | None:
    with _lock:
        servers = list(_servers.items())
    for server, options in servers:
        for client_id, connection in vp.live_connections(server):
            if connection is websocket:
                return server, client_id, options
    return None


async def _guarded_consumer(
    websocket: vp.Connection, handle_message: Callable[[vp.Message], None], message_class: type[vp.Message]
) -> None:
    owner = _owner(websocket)
    if owner is None:  # a viser server the app did not register: viser's own loop
        return await vp.viser_message_consumer(websocket, handle_message, message_class)
    websocket.protocol.max_message_size = MAX_MESSAGE_BYTES
    _meter_tasks(asyncio.get_running_loop())
    tab = Tab(owner[0], owner[1], handle_message, owner[2])
    _sender.set(owner[1])  # this task's context: the tasks viser makes for each message copy it
    try:
        while True:
            raw = await websocket.recv()
            wait = tab.bucket.wait()
            if wait > 0.0:
                await asyncio.sleep(wait)  # stop reading: the sender waits, nobody else
            if not isinstance(raw, bytes):
                tab.refuse("a text frame (viser speaks binary); closing the connection")
                await websocket.close(1003, "binary messages only")
                return
            t0 = time.thread_time()
            try:
                message = message_class.deserialize(raw)
            except Exception as exc:  # not viser's format: this connection only is closed
                tab.refuse(f"a malformed message ({type(exc).__name__}); closing the connection")
                await websocket.close(1007, "malformed message")
                return
            if not isinstance(message, vp.ViewerCameraMessage):
                owed = tab.owed()
                if owed > 0.0:  # this address's CPU budget is spent: its tabs wait, nobody else does
                    why = f"this computer's changes cost the server more than its share: they wait {owed:.1f} s"
                    tab.tell("waiting", why)
                    await asyncio.sleep(owed)
            tab.take(message)
            # the loop's own work for it (decoding, checks, dispatch): a refused message's is its address's alone
            tab.options.account(tab.client_id, time.thread_time() - t0, edit=tab.accepted and is_edit(message))
            if not tab.drained.is_set() and tab.options.edits.share.tokens() <= 0.0:
                await tab.drained.wait()  # the class's edits wait for the worker's share: this tab is not read meanwhile
    finally:
        tab.close()


def address(server: viser.ViserServer, client_id: int) -> str:
    """The address a tab's costs are charged to: the one the front saw (CLIENT_HEADER, believed from a loopback peer
    only), else the websocket's peer."""
    seen = vp.request_headers(server, client_id)
    if seen is None:
        return "?"
    headers, peer = seen
    host = str(peer[0]) if peer else "?"
    given = headers.get(CLIENT_HEADER) if host in ("127.0.0.1", "::1") else None
    return str(given)[:64] if given else host
