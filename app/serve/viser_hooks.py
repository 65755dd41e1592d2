"""The server's hooks into viser's private API: every reach of app.serve into viser's internals, in one module.

Why this module exists: the app serves a classroom from one process, and viser 1.1 has no public way to do five things
a shared server needs, so the app reaches under its API here, and only here (tests/test_layers.py fails on a private
name of a dependency anywhere else but viewer/viser_private.py, the drawing's own hooks). viser is pinned to 1.1.x in
pyproject.toml: a new minor version is checked here first. Each hook below is a paragraph that can go to
viser's issue tracker as it stands: what viser does today, the public API that would replace the hook, and why the
project needs it.

**A per-connection message filter** (:func:`replace_message_consumer`, :data:`viser_message_consumer`,
:func:`live_connections`, :data:`CLIENT_MESSAGES` and the message classes). Today every websocket's read loop
(``viser.infra._infra._message_consumer``) decodes each frame and dispatches it: any property of any widget (not only
its value), a value of any type, as fast as the socket delivers; the server cannot see, refuse, delay or rate-limit a
message before its callbacks run. Proposed: ``ViserServer(message_filter=...)``, an async callable
``(client: ClientHandle, message) -> bool`` awaited before dispatch (it may sleep to throttle its sender), with the
client-to-server message classes exported (``viser.messages``). The project needs it because one server serves a
class: a tab that floods or forges messages must slow itself and nobody else (app.serve.guard), and a read-only
watcher's tab must not move the teacher's sliders. Today the app replaces the read loop module-wide and finds the tab
of a websocket among the server's private ``_websock_server._live_connections``.

**The request's headers** (:func:`request_headers`). Today a ``ClientHandle`` does not say which HTTP request opened
its websocket; the headers and the peer address are on the private connection object. Proposed:
``ClientHandle.request`` (path, headers, remote address of the websocket request, read-only). The project needs it
because its front (a reverse proxy in the same machine) marks the teacher's tab of a shared demonstrator and the
browser's address in headers; without them every tab looks like 127.0.0.1.

**A thread-safe message-buffer push** (:func:`loop_safe_message_events`, :class:`LoopSafeEvent`,
:func:`wakeups_batched`). Today ``AsyncMessageBuffer.push`` calls ``message_event.set()`` on an ``asyncio.Event``
from whatever thread pushes (besides scheduling the same set on the event loop), and ``atomic_end`` schedules one
``call_soon_threadsafe`` per block. ``Event.set`` walks the event's waiters while the loop may be adding or removing
one: under load (watchers' camera messages at 30 Hz) it raised "deque mutated during iteration" into the pushing
thread; and one wake-up per block writes to the loop's self-pipe once per tab and frame (10 % of a worker's time at
10 tabs). Proposed: a push that, off the loop's thread, only schedules the set (one pending at a time), and a
``ViserServer.batch()`` context in which a thread's pushes to any number of clients wake the loop once at its end.
The project needs it because its simulation ticker, a thread of its own, updates every tab 30 times a second.
Today every buffer viser makes is of a subclass (:class:`LoopSafeBuffer`), put in place of viser's class in
``viser.infra._infra``, whose event sets from another thread are scheduled, held within a batch.

**Re-sending a widget's value** (:func:`resend_value`). Today a handle's ``value`` setter sends nothing when the value
is unchanged (and runs the widget's callbacks when it is not). A tab whose edit the server refused (a watcher's, a
value out of bounds) still shows what it typed, while the server's value never changed. Proposed:
``GuiInputHandle.sync()``: send the current value to the client(s) again without running callbacks. The project needs
it so that a refused edit is visibly undone in the tab that made it.

**A cost hook for callbacks** (:func:`wrap_callbacks`). Today callbacks run in the server's private thread pool
(``ViserServer._thread_executor``), created in ``__init__`` and handed to every GUI and scene API, with no way to
observe or wrap them. Proposed: ``ViserServer(callback_executor=...)`` (any ``concurrent.futures.Executor``). The
project needs it to charge the CPU time a tab's callbacks take to that tab, so the fair share slows the sender of
costly changes and not its neighbours. Today the pool's class is swapped for a subclass whose ``submit`` wraps.

(:func:`connected_client` is public API: ``ViserServer.get_clients()``, which copies the mapping under viser's lock on
each call; a ``get_client(client_id)`` would spare the guard that copy on every message it looks a tab up for.)

(Reading a GUI's widgets, :func:`viewer.viser_private.widget_state` and ``gui_input_handle(s)``, is shared with the
pages and lives with the drawing's hooks.)
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import threading
from collections.abc import Awaitable, Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from typing import ParamSpec, TypeVar, cast

import viser
from viser import _messages
from viser.infra import _async_message_buffer, _infra
from websockets.asyncio.server import ServerConnection

from viewer.viser_private import InputHandle
from viewer.viser_private import gui_input_handle as gui_input_handle  # the guard reads the widget a message is for
from viewer.viser_private import widget_state as widget_state

# ---------------------------------------------------------------------- viser's wire messages
Message = _infra.Message
"""What a tab sends and viser's read loop decodes (each class below is one)."""
Connection = ServerConnection
"""A tab's websocket, as viser's server holds it (the websockets library's)."""
ViewerCameraMessage = _messages.ViewerCameraMessage
GuiUpdateMessage = _messages.GuiUpdateMessage
GuiButtonHoldMessage = _messages.GuiButtonHoldMessage
TransformControlsUpdateMessage = _messages.TransformControlsUpdateMessage
TransformControlsDragStartMessage = _messages.TransformControlsDragStartMessage
TransformControlsDragEndMessage = _messages.TransformControlsDragEndMessage
SceneNodeClickMessage = _messages.SceneNodeClickMessage
ScenePointerMessage = _messages.ScenePointerMessage

CLIENT_MESSAGES = (
    ViewerCameraMessage,
    GuiUpdateMessage,
    GuiButtonHoldMessage,
    TransformControlsUpdateMessage,
    TransformControlsDragStartMessage,
    TransformControlsDragEndMessage,
    SceneNodeClickMessage,
    ScenePointerMessage,
)
"""Message types a tab of the app may send (the app asks for no renders, uploads or local storage)."""


# ---------------------------------------------------------------------- a per-connection message filter
viser_message_consumer = _infra._message_consumer
"""viser's own per-connection read loop (for servers the guard does not watch)."""


Consumer = Callable[[Connection, Callable[[Message], None], type[Message]], Awaitable[None]]
"""A per-connection read loop: (websocket, dispatch one message, the message class to decode with)."""


def message_consumer() -> Consumer:
    """viser's per-connection read loop as it is now (viser's own, or the one that replaced it)."""
    return _infra._message_consumer


def replace_message_consumer(consumer: Consumer) -> None:
    """Make ``consumer`` viser's per-connection read loop, for every connection from now on (of every server)."""
    _infra._message_consumer = consumer  # type: ignore[assignment]


def live_connections(server: viser.ViserServer) -> Iterator[tuple[int, Connection]]:
    """(client id, websocket connection) of every tab connected to ``server``."""
    for client_id, connection in list(server._websock_server._live_connections.items()):
        yield int(client_id), connection


def connected_client(server: viser.ViserServer, client_id: int) -> viser.ClientHandle | None:
    """The ClientHandle of a connected tab, None once viser has forgotten it (public API, beside the guard's hooks)."""
    return server.get_clients().get(client_id)


# ---------------------------------------------------------------------- the request's headers
def request_headers(server: viser.ViserServer, client_id: int) -> tuple[Mapping[str, str], Sequence[object]] | None:
    """The headers (a case-insensitive mapping) and the peer address of a connected tab's websocket request:
    ``(headers, (host, port))``; None once it is gone."""
    connection = server._websock_server._live_connections.get(client_id)
    if connection is None or connection.request is None:
        return None
    return connection.request.headers, connection.remote_address


# ---------------------------------------------------------------------- a cost hook for callbacks
Job = Callable[[], object]
"""A callback's job, as viser submits it to its threads."""
P = ParamSpec("P")
R = TypeVar("R")


class _WrappingExecutor(ThreadPoolExecutor):
    """viser's callback pool, once :func:`wrap_callbacks` has swapped its class: every job runs as ``wrap(job)``."""

    wrap: Callable[[Job], Job]

    def submit(self, fn: Callable[P, R], /, *args: P.args, **kwargs: P.kwargs) -> Future[R]:
        job = self.wrap(functools.partial(fn, *args, **kwargs))
        return cast("Future[R]", super().submit(job))  # wrap's job returns what the job it wraps returns


def wrap_callbacks(server: viser.ViserServer, wrap: Callable[[Job], Job]) -> None:
    """Every job ``server`` submits to its callback threads from now on runs as ``wrap(job)`` (``wrap`` is called
    where the job is submitted, in the submitting task's context)."""
    executor = server._thread_executor
    executor.__class__ = _WrappingExecutor  # the same pool (the GUI and scene APIs hold it), submitting through wrap
    assert isinstance(executor, _WrappingExecutor)
    executor.wrap = wrap


# ---------------------------------------------------------------------- no echo of a tab's own edit
def drop_echo(handle: InputHandle) -> None:
    """A widget of one tab's own GUI: viser echoes each value that tab sends to "the other tabs" of its GUI (there are
    none: a message queued into the tab's buffer and a wake-up of the loop, for nothing); the echo is dropped.

    Upstream: viser could skip the echo when a GUI has one client (a client-scoped GUI never has another), or take a
    ``sync=False`` option per widget; then this hook goes."""
    handle._impl.sync_cb = None


# ---------------------------------------------------------------------- re-sending a widget's value
def resend_value(handle: InputHandle) -> None:
    """Send a widget's current value to its GUI's tab(s) again, without running its callbacks (a refused edit undone)."""
    impl = handle._impl
    impl.gui_api._websock_interface.queue_message(_messages.GuiUpdateMessage(impl.uuid, {"value": impl.value}))


# ---------------------------------------------------------------------- a thread-safe message-buffer push
class LoopSafeEvent(asyncio.Event):
    """An asyncio.Event whose ``set`` from a thread other than its loop's is scheduled on that loop (never run there).

    One scheduled set at a time: the ticker pushes thousands of messages a second, and each
    ``call_soon_threadsafe`` writes to the loop's wake-up pipe (5 % of a worker's time at 12 tabs); while a set is
    on its way, or the event is set (viser's consumer clears it before it reads the buffer), another adds nothing.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__()
        self.home = loop
        self._pending = False

    def _set_here(self) -> None:
        self._pending = False
        super().set()

    def set(self) -> None:
        try:
            running: asyncio.AbstractEventLoop | None = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self.home:
            super().set()
            return
        if self._pending or self.is_set():
            return
        self._pending = True
        held = getattr(_batch, "events", None)
        if held is not None:  # inside wakeups_batched: scheduled with the others at its end
            held.append(self)
            return
        try:
            self.home.call_soon_threadsafe(self._set_here)
        except RuntimeError:  # the loop is closed (teardown): nobody waits
            self._pending = False


_batch = threading.local()


def _set_all(events: list[LoopSafeEvent]) -> None:
    for event in events:
        event._set_here()


@contextmanager
def wakeups_batched() -> Iterator[None]:
    """Within, a :class:`LoopSafeEvent` set from this thread is held; at the end, every held event is set with one
    ``call_soon_threadsafe`` per event loop (the ticker: one wake-up of the server's loop per tick)."""
    if getattr(_batch, "events", None) is not None:  # nested: the outer one schedules
        yield
        return
    _batch.events = []
    try:
        yield
    finally:
        held: list[LoopSafeEvent] = _batch.events
        _batch.events = None
        by_loop: dict[asyncio.AbstractEventLoop, list[LoopSafeEvent]] = {}
        for event in held:
            by_loop.setdefault(event.home, []).append(event)
        for loop, events in by_loop.items():
            try:
                loop.call_soon_threadsafe(_set_all, events)
            except RuntimeError:  # the loop is closed (teardown): nobody waits
                for event in events:
                    event._pending = False


@dataclasses.dataclass
class LoopSafeBuffer(_async_message_buffer.AsyncMessageBuffer):
    """viser's message buffer with a :class:`LoopSafeEvent`, and an ``atomic_end`` that wakes its consumer through that
    event (batched within a tick) instead of a ``call_soon_threadsafe`` of its own for every block. (A dataclass again,
    as viser's is: its ``__init__`` then runs ``__post_init__``.)"""

    def __post_init__(self) -> None:
        self.message_event = LoopSafeEvent(self.event_loop)

    def atomic_end(self) -> None:
        with self.buffer_lock:
            self.atomic_counter -= 1
            should_flush = self.atomic_counter == 0
        if should_flush:
            self.message_event.set()


def loop_safe_message_events() -> None:
    """Every message buffer viser makes from now on is a :class:`LoopSafeBuffer` (in every server of the process;
    calling it again changes nothing)."""
    # the module-level name viser's server code looks up whenever it makes a buffer (a class: mypy refuses `=`)
    setattr(_infra, "AsyncMessageBuffer", LoopSafeBuffer)  # noqa: B010
