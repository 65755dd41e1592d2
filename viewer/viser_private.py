"""Every reach into a private API of viser or Pinocchio, in one module: what each is for, and what would replace it.

The versions these were written against are pinned in pyproject.toml (viser 1.1.x, Pinocchio 3.x-4.x; the
pins name this module): a new minor version must be checked here first. tests/test_layers.py fails if a
private name of a dependency is used anywhere else in app/, lessons/ or vpp/.

viser 1.1
---------
* The guard (app.serve.guard) reads every message a tab sends before viser dispatches it. viser has no
  public hook for that, so :func:`replace_message_consumer` swaps its per-connection read loop
  (``viser.infra._infra._message_consumer``), and :func:`live_connections`, :func:`connected_client`,
  :func:`gui_input_handle` and :func:`widget_state` let it find which tab and which widget a message is
  about. Public replacement: a message filter / rate limit in ``ViserServer`` itself.
* :func:`wrap_callbacks`: the guard charges the CPU time of the callbacks a tab's message runs to that tab (the
  fair share then slows the sender of costly changes, not its neighbours); viser runs them in its private thread
  pool (``ViserServer._thread_executor``), whose ``submit`` is wrapped. Public replacement: a per-client cost
  or callback-executor hook in ``ViserServer``.
* :func:`request_headers`: the headers of a tab's websocket request (the front marks the teacher's tab of a
  shared demonstrator with one); viser's ``ClientHandle`` does not expose its request. Public replacement:
  ``ClientHandle.request`` (path and headers of the websocket request).
* :func:`gui_input_handles`: every input widget of a GUI (a watcher's panel is made read-only, and its values
  follow the teacher's, widget by widget). Public replacement: an iterator over a GUI API's handles.
* :data:`CLIENT_MESSAGES` and the Set*Message classes: viser's wire messages (``viser._messages``). Public
  replacement: none (the protocol is viser's internal contract).
* :func:`send_position`, :func:`send_wxyz`: a scene node's pose without the ``np.allclose`` the public
  setters run first, which costs more than the message at 30 poses a tick. Public replacement: the
  ``position`` / ``wxyz`` setters, if they skipped the comparison (or a batch pose update).
* :func:`send_plot_data`: uPlot data sent as float32 (the public ``data`` setter casts to float64, twice
  the bytes on the wire, although the client takes any typed array). Public replacement: a ``data``
  setter that keeps the dtype.
* :func:`loop_safe_message_events`: viser's message buffer (``viser.infra._async_message_buffer.AsyncMessageBuffer``)
  calls ``message_event.set()`` on an ``asyncio.Event`` from whatever thread pushes a message (the app's ticker),
  besides scheduling it on the event loop; ``Event.set`` walks the event's waiters while the loop may be adding or
  removing one, so a busy loop (watchers' camera messages at 30 Hz) sometimes raised "deque mutated during
  iteration" into the ticker. Each buffer's event is replaced by one whose ``set`` from another thread is only
  scheduled on its loop (viser schedules it there anyway). Within :func:`wakeups_batched` (the ticker's tick) those
  schedules are held and made at the end, one per loop for every buffer pushed to: a wake-up per tick, not one per
  tab and frame (each writes to the loop's wake-up pipe: 10 % of a worker's time at 10 tabs each). Public
  replacement: a thread-safe push in viser (with a batch of pushes). ``atomic_end`` is replaced by the same code
  waking its consumer through the event.
* :func:`resend_value`: a refused edit (a watcher's, or a value out of bounds) must be undone in the tab that
  typed it, whose box shows what it typed; the server's value did not change, so the public setter, which
  skips an unchanged value (and would run the widget's callbacks), sends nothing. Public replacement: a
  ``GuiInputHandle.sync()`` (send the current value again).
* :func:`on_every_new_server`: the lesson pages build their own ``ViserServer``; run under the app, each
  must be guarded as soon as it exists, so the constructor is wrapped. Public replacement: a server
  factory argument in the lessons' ``Page`` (or a global hook in viser).

Pinocchio 3/4
-------------
* :class:`MeshFilesOnce`: ``ViserVisualizer._add_mesh_from_path`` reads and converts a mesh file for every
  arm it draws (a UR5 costs 0.46 s per tab); this mixin routes it to the subclass's own
  ``add_mesh_file``, which reads each file once per process. Public replacement: a mesh cache in
  ``ViserVisualizer`` (or a public loader hook).
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import viser
from viser import _messages
from viser.infra import _async_message_buffer, _infra

# ---------------------------------------------------------------------- viser's wire messages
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


# ---------------------------------------------------------------------- the guard's hooks
viser_message_consumer = _infra._message_consumer
"""viser's own per-connection read loop (for servers the guard does not watch)."""


def replace_message_consumer(consumer: Callable[..., Any]) -> None:
    """Make ``consumer`` viser's per-connection read loop, for every connection from now on (of every server)."""
    _infra._message_consumer = consumer  # type: ignore[assignment]


def live_connections(server: viser.ViserServer) -> Iterator[tuple[int, Any]]:
    """(client id, websocket connection) of every tab connected to ``server``."""
    for client_id, connection in list(server._websock_server._live_connections.items()):
        yield int(client_id), connection


def connected_client(server: viser.ViserServer, client_id: int) -> viser.ClientHandle | None:
    """The ClientHandle of a connected tab, None once viser has forgotten it."""
    return server._connected_clients.get(client_id)


def gui_input_handle(gui: Any, uuid: str) -> Any:
    """The widget handle of ``uuid`` in a GUI API (a client's or the server's), None if it has none."""
    return gui._gui_input_handle_from_uuid.get(uuid)


def widget_state(handle: Any) -> Any:
    """A widget's internal state: ``.props`` (label, min, max, options, visible, disabled), ``.value``, ``.removed``,
    ``.is_button``."""
    return handle._impl


def wrap_callbacks(server: viser.ViserServer, wrap: Callable[[Callable[[], Any]], Callable[[], Any]]) -> None:
    """Every job ``server`` submits to its callback threads from now on runs as ``wrap(job)`` (``wrap`` is called
    where the job is submitted, in the submitting task's context)."""
    executor = server._thread_executor
    submit = executor.submit

    def wrapped_submit(fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Any:
        return submit(wrap(lambda: fn(*args, **kwargs)))

    executor.submit = wrapped_submit  # type: ignore[method-assign]


def request_headers(server: viser.ViserServer, client_id: int) -> Any:
    """The headers (a case-insensitive mapping) and the peer address of a connected tab's websocket request:
    ``(headers, (host, port))``; None once it is gone."""
    connection = server._websock_server._live_connections.get(client_id)
    if connection is None or connection.request is None:
        return None
    return connection.request.headers, connection.remote_address


def gui_input_handles(gui: Any) -> list[Any]:
    """Every input widget handle of a GUI API (a client's or the server's), buttons included."""
    return list(gui._gui_input_handle_from_uuid.values())


# ---------------------------------------------------------------------- fast scene and plot updates
def send_position(handle: Any, position: list[float]) -> None:
    """Set a scene node's position, the caller having checked that it moved (what the setter does after its check)."""
    impl = handle._impl
    impl.position[:] = position
    impl.api._queue_scene_message(_messages.SetPositionMessage(impl.name, (position[0], position[1], position[2])))


def send_wxyz(handle: Any, wxyz: list[float]) -> None:
    """As :func:`send_position`, for the orientation (a unit quaternion w, x, y, z)."""
    impl = handle._impl
    impl.wxyz[:] = wxyz
    impl.api._queue_scene_message(_messages.SetOrientationMessage(impl.name, (wxyz[0], wxyz[1], wxyz[2], wxyz[3])))


def send_plot_data(handle: Any, data: tuple[Any, ...]) -> None:
    """Replace a uPlot's data with arrays of any dtype (float32 here), keeping the handle's own copy in step."""
    handle._impl.props.data = data
    handle._queue_update("data", data)


# ---------------------------------------------------------------------- viser's message buffers, from any thread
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


def loop_safe_message_events() -> None:
    """Every message buffer viser makes from now on gets a :class:`LoopSafeEvent` (once per process)."""
    cls = _async_message_buffer.AsyncMessageBuffer
    if getattr(cls, "_vpp_loop_safe", False):
        return
    init = cls.__init__

    def init_loop_safe(self: Any, *args: Any, **kwargs: Any) -> None:
        init(self, *args, **kwargs)
        self.message_event = LoopSafeEvent(self.event_loop)

    def atomic_end_loop_safe(self: Any) -> None:
        """viser's ``atomic_end``, whose wake-up of the consumer goes through the event (batched in a tick) instead of
        a ``call_soon_threadsafe`` of its own for every block."""
        with self.buffer_lock:
            self.atomic_counter -= 1
            should_flush = self.atomic_counter == 0
        if should_flush:
            self.message_event.set()

    cls.__init__ = init_loop_safe  # type: ignore[method-assign]
    cls.atomic_end = atomic_end_loop_safe  # type: ignore[method-assign]
    cls._vpp_loop_safe = True  # type: ignore[attr-defined]


def drop_echo(handle: Any) -> None:
    """A widget of one tab's own GUI: viser echoes each value that tab sends to "the other tabs" of its GUI (there are
    none: a message queued into the tab's buffer and a wake-up of the loop, for nothing); the echo is dropped."""
    handle._impl.sync_cb = None


def resend_value(handle: Any) -> None:
    """Send a widget's current value to its GUI's tab(s) again, without running its callbacks (a refused edit undone)."""
    impl = handle._impl
    impl.gui_api._websock_interface.queue_message(_messages.GuiUpdateMessage(impl.uuid, {"value": impl.value}))


# ---------------------------------------------------------------------- every server of a process
def on_every_new_server(callback: Callable[[viser.ViserServer], None]) -> None:
    """Call ``callback(server)`` on every ViserServer made in this process from now on, as soon as it exists."""
    init = viser.ViserServer.__init__

    def init_then_call(self: viser.ViserServer, *args: Any, **kwargs: Any) -> None:
        init(self, *args, **kwargs)
        callback(self)

    viser.ViserServer.__init__ = init_then_call  # type: ignore[method-assign]


# ---------------------------------------------------------------------- Pinocchio's viser visualiser
class MeshFilesOnce:
    """Mixin for a ``pinocchio.visualize.ViserVisualizer`` subclass: its mesh files go through the subclass's
    ``add_mesh_file(name, mesh_path, color, scale)`` (Pinocchio's private ``_add_mesh_from_path``)."""

    def add_mesh_file(self, name: str, mesh_path: str, color: Any, scale: Any) -> Any:
        raise NotImplementedError

    def _add_mesh_from_path(self, name: str, mesh_path: str, color: Any, scale: Any) -> Any:
        return self.add_mesh_file(name, mesh_path, color, scale)
