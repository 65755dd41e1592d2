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
- updates of one widget (and camera and gizmo moves) are coalesced: at most
  one per COALESCE_S is dispatched, the latest value always arrives;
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
- what a tab's callbacks cost in CPU time, and the threads they start, is charged to its address
  (app.serve.budget), and so is the event loop's own work on each of its messages (decoding, these checks, the
  dispatch); while that address is in debt its messages wait (the sender waits, with a notice);
- a read-only tab (``read_only``: a watcher of a shared demonstrator) may only
  move its camera and use the widgets marked ``Role.WATCHER``; anything else is refused, with a
  notification to that tab only;
- anything else is refused: a bounded log line (LOG_BURST per tab, then
  one per LOG_EVERY_S) and, for a widget value, a notification in the tab.
"""

from __future__ import annotations

import asyncio
import contextvars
import functools
import logging
import math
import threading
import time
import warnings
from collections.abc import Callable

import viser

from app.live import costs
from app.page.roles import Role, role_of
from app.serve import viser_hooks as vp
from app.serve.budget import MAX_WAIT_S, THREADS, Budgets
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

ALLOWED = vp.CLIENT_MESSAGES
"""Message types a tab of the app may send (the app asks for no renders, uploads or local storage)."""
COALESCED = (vp.ViewerCameraMessage, vp.TransformControlsUpdateMessage)

log = logging.getLogger("vpp-app")

# viser warns with the whole value when a decoded field does not match its annotation (a camera of 5,000
# coordinates: a 25 kB line per message); the guard refuses such a message in one bounded line (malformed).
warnings.filterwarnings("ignore", message=r"\[viser\] .* does not match annotation", category=UserWarning)

Charge = Callable[[int, float], None]
"""(client id, CPU seconds) -> None: what a tab's callbacks cost."""


class Options:
    """How one server's tabs are guarded beyond the common rules; ``budgets``: what each address may cost
    (app.serve.budget), ``addresses``: client id -> its address, while its tab is open."""

    def __init__(self, read_only: Callable[[int], bool] | None = None, charge: Charge | None = None) -> None:
        self.read_only, self.charge = read_only, charge
        self.budgets = Budgets()
        self.addresses: dict[int, str] = {}

    def account(self, client_id: int, seconds: float) -> None:
        """``seconds`` of CPU a tab caused: to its session's fair share (``charge``) and to its address's budget."""
        if self.charge is not None:
            self.charge(client_id, seconds)
        addr = self.addresses.get(client_id)
        if addr is not None:
            self.budgets.charge(addr, seconds)


_servers: dict[viser.ViserServer, Options] = {}
_lock = threading.Lock()
_sender: contextvars.ContextVar[int | None] = contextvars.ContextVar("vpp_guard_sender", default=None)
"""The client id of the tab whose message is being dispatched (viser's tasks copy it to the callbacks they submit)."""


def guard(server: viser.ViserServer, read_only: Callable[[int], bool] | None = None, charge: Charge | None = None) -> None:
    """Put ``server``'s tabs under the guard (from their next connection on); ``read_only(client_id)`` says which tabs
    may only watch, ``charge(client_id, seconds)`` receives the CPU time of each callback a tab's message ran."""
    with _lock:
        vp.replace_message_consumer(_guarded_consumer)
        known = server in _servers
        _servers[server] = Options(read_only, charge)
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
    """``fn`` (a callback job viser submits to its threads), its CPU time charged to the tab that caused it, if any,
    and so is the CPU time of each thread it starts (read while that thread runs: app.serve.budget.ThreadCharges)."""
    sender = _sender.get()
    if sender is None:
        return fn

    def run() -> object:
        t0 = time.thread_time()
        before = set(threading.enumerate())
        opts0 = options()
        addr = None if opts0 is None else opts0.addresses.get(sender, f"tab {sender}")
        payer = None if opts0 is None or addr is None else costs.Payer(addr, functools.partial(opts0.account, sender))
        try:
            with costs.paying(payer):  # work it hands to another thread (a check, a replay) is paid by this tab's address
                return fn()
        finally:
            try:
                opts = options()
                if opts is not None:
                    opts.account(sender, time.thread_time() - t0)
                    account = functools.partial(opts.account, sender)
                    for thread in set(threading.enumerate()) - before:  # started by this callback (or, rarely, beside it)
                        if not getattr(thread, costs.SELF_CHARGED, False):  # a replay's thread charges itself
                            THREADS.track(thread, account)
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
        for gui in (client.gui if client is not None else None, self.server.gui):
            handle = None if gui is None else vp.gui_input_handle(gui, uuid)
            if handle is not None:
                return handle
        return None

    def read_only(self) -> bool:
        ro = self.options.read_only
        return ro is not None and ro(self.client_id)

    def take(self, message: vp.Message) -> None:
        """Dispatch, coalesce, or refuse one decoded message."""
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
        self.dispatch(message)

    def _undo(self, handle: vp.InputHandle | None) -> None:
        """The tab's box back to the widget's value (a refused edit shows what was typed until the server says otherwise)."""
        if handle is not None and not vp.widget_state(handle).is_button:
            try:
                vp.resend_value(handle)
            except Exception:  # a widget removed meanwhile: nothing to undo
                pass

    def _click(self, message: vp.GuiUpdateMessage, every: float = CLICK_EVERY_S) -> None:
        now = time.monotonic()
        key = f"click:{message.uuid}:{message.updates['value']}"  # each button of a group is a button
        if now - self.last.get(key, -math.inf) < every:
            self.refused += 1  # a click too soon after the last: dropped (a person cannot click this fast)
            return
        self.last[key] = now
        self.dispatch(message)

    def _coalesce(self, key: str, message: vp.Message, every: float = COALESCE_S) -> None:
        now = time.monotonic()
        wait = self.last.get(key, -math.inf) + every - now
        if wait <= 0.0 and key not in self.pending:
            self.last[key] = now
            self.dispatch(message)
            return
        self.pending[key] = message
        if key not in self.timers:
            self.timers[key] = asyncio.get_running_loop().call_later(max(wait, 0.0), self._flush, key)

    def _costly(self, key: str, message: vp.Message) -> None:
        """One costly change per COSTLY_EVERY_S from this tab, over all costly widgets: the others wait in order (the
        latest value of each widget, one click of each button)."""
        now = time.monotonic()
        wait = self.last.get("costly", -math.inf) + COSTLY_EVERY_S - now
        if wait <= 0.0 and not self.costly:
            self.last["costly"] = now
            self.dispatch(message)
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
        self.dispatch(message)
        if self.costly:
            self.timers["costly"] = asyncio.get_running_loop().call_later(COSTLY_EVERY_S, self._flush_costly)

    def _flush(self, key: str) -> None:
        self.timers.pop(key, None)
        message = self.pending.pop(key, None)
        if message is not None:
            self.last[key] = time.monotonic()
            self.dispatch(message)

    def close(self) -> None:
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
            tab.options.account(tab.client_id, time.thread_time() - t0)  # the loop's own work for it: decoding, checks, dispatch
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
