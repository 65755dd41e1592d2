"""The app server: a viser.ViserServer, one Session + View per tab (or one shared), and a ticker.

The ticker is one thread that, RATE_HZ times a second, advances every
session by the wall-clock time since its last advance (times its speed) and
publishes its view. Pacing matters: a loop that publishes as fast as it can
starves viser's own thread of the interpreter. Sessions are created on
connect and dropped on disconnect; a fault or a dead connection in one
session never stops the others, and a view that cannot be built says why in
its tab.

Fair share: the ticker measures what each session costs (CPU seconds of the
ticker thread per second of wall clock, were it run in real time: stepping
and publishing, a scene rebuild included; CPU time, so that waiting for the
interpreter lock or for a core does not count as cost). While the sum stays under BUDGET
every session runs in real time; past it, the sessions that cost the most
get a speed factor f < 1 (max-min fairness: the cheap ones keep real time,
the others share what is left equally) and are ticked on a fraction f of
the ticks only, advancing f times the wall clock. So a tab that makes its
own session expensive (a robot rebuilt on every frame) slows itself and its
frames, not its neighbours. A session the ticker reached late (another
session's tick took long) catches up, up to app.live.session.CATCH_UP_S. What a tab may
send, and how fast, is app.serve.guard's; the CPU time of the callbacks a tab's
messages run (a robot rebuilt, a scenario started) is charged to its session's cost too. Everything the tabs'
edits cause together is bounded apart from the ticker: the guard dispatches them within the worker's edit share
(app.serve.budget.EditShare, a fraction of what this process gets and no more than the ticker leaves:
:meth:`App.room`), so a class dragging sliders delays its edits, never the ticks; the stability checks and the
exports they ask for run in child processes (app.live.offload).

Shared with a teacher (``teacher_key``, under the front's ``--shared``): one
Session and one scene for every tab, and a panel per tab: the tab whose
websocket request carries the key (the front adds it for the browser that
opened the teacher's address) drives; every other tab watches, its widgets
shown disabled and following the teacher's values, and the guard refuses
what it sends (a notification to that tab only); the page's side of it (a
panel per tab, the teacher's values mirrored, a watcher's widgets read-only)
is app.page.shared's. Without a key, shared means one panel that every tab
drives.
"""

from __future__ import annotations

import concurrent.futures
import hmac
import logging
import os
import threading
import time
import warnings
from typing import TypeVar

import viser

from app.live import offload
from app.live.lane import fresh_robot
from app.live.session import CATCH_UP_S, Session
from app.page.shared import SharedPanels
from app.page.view import View
from app.serve import guard
from app.serve import viser_hooks as vp
from app.serve.hosts import browser_host
from app.serve.lessons import LessonCatalog
from app.serve.limits import RateLog
from app.serve.pool import LessonPool
from app.serve.workers import HEARTBEAT_ENV, TEACHER_HEADER
from viewer.arm import warm_meshes
from vpp.robot import robot_names

RATE_HZ = 30.0
"""Scene and plot updates per second."""

LABEL = "vpp · prescribed performance with vanishing vector fields"

BUDGET = 0.8
"""Share of the wall clock the ticker may spend on sessions before the most expensive ones are slowed
(the rest is for viser's own thread, which sends the frames). A session's cost is the wall time its ticks take
per second of real time it is given, not their CPU time: what other threads of the interpreter take (the edits'
share, viser's loop) and what other processes take of the cores lengthens a tick as much as the session's own
work, and a tick longer than the period is a frame lost for every tab of the worker."""
MIN_FACTOR = 0.02
"""Slowest a session is run by the fair share (times real time)."""
COST_SMOOTHING = 0.2
"""Weight of the newest tick in a session's cost estimate (an exponential moving average)."""
HEARTBEAT_EVERY_S = 0.25
"""How often the ticker writes the time of its last tick to the front's heartbeat file (HEARTBEAT_ENV) [s]."""

log = logging.getLogger("vpp-app")
ViewKey = int | str
"""A view's key: the client id of its tab, or "shared" (one view for every tab)."""
K = TypeVar("K")

# A tab that closes mid-frame: the ticker may publish once more before the disconnect callback drops its view.
warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection", category=UserWarning)


class App:
    """Start with :meth:`start`, stop with :meth:`stop`; ``sessions`` maps a client id (or "shared") to its Session."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        robot: str = "paper",
        shared: bool = False,
        rate_hz: float = RATE_HZ,
        lessons: LessonCatalog | None = None,
        teacher_key: str | None = None,
    ) -> None:
        self.host, self.port, self.robot, self.shared = host, int(port), robot, bool(shared)
        self.teacher_key = teacher_key if self.shared and teacher_key else None
        self.shared_panels: SharedPanels | None = None  # shared with a teacher: every tab's panel (app.page.shared)
        self._debt: dict[ViewKey, float] = {}  # key -> CPU seconds its tab's callbacks took since its last tick
        self._debt_lock = threading.Lock()
        self._rebuilding: set[ViewKey] = set()  # keys whose view is being rebuilt in the rebuild thread
        self._rebuilder = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="vpp-rebuild")
        self.lessons = lessons if lessons is not None else LessonPool(host)
        self.period = 1.0 / float(rate_hz)
        self.views: dict[ViewKey, View] = {}
        self._views_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.server: viser.ViserServer | None = None
        self.ticks = 0
        self.tick_seconds = 0.0  # wall time spent inside ticks (load figure)
        self.cost: dict[ViewKey, float] = {}  # key -> ticker CPU seconds per wall second at real time (estimated)
        self.factor: dict[ViewKey, float] = {}  # key -> times real time the fair share allows now
        self.demand = 0.0  # what the sessions' ticks take of the wall clock at real time, together (sum of cost)
        self._credit: dict[ViewKey, float] = {}  # key -> ticks owed to a slowed session (it is ticked at 1)
        self.shared_failures = 0  # publishes of the shared view that failed (each retried on the next tick)
        self._log_once = RateLog(log, 10.0)
        path = os.environ.get(HEARTBEAT_ENV)
        self._heartbeat = os.open(path, os.O_WRONLY | os.O_CREAT, 0o600) if path else None
        self._beat = 0.0

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> App:
        vp.loop_safe_message_events()  # the ticker pushes messages from its own thread (see app.serve.viser_hooks)
        offload.start()  # the child processes of the checks and exports (app.live.offload), importing beside the start
        warm_meshes(Session(self.robot).sim.robot.visual_model)  # fail early on a bad robot name; warm the caches
        # every other robot a tab may switch to, beside the first tabs: its first use must not stall its neighbours' frames
        threading.Thread(target=_warm_every_robot, name="vpp-warm", daemon=True).start()
        server = viser.ViserServer(host=self.host, port=self.port, label=LABEL, verbose=False)
        self.server = server
        guard.guard(server, read_only=self._read_only if self.teacher_key else None, charge=self._charge, room=self.room)
        server.initial_camera.position = (1.5, -1.1, 1.1)
        server.initial_camera.look_at = (0.25, 0.25, 0.35)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        if self.shared and self.teacher_key:
            self.shared_panels = SharedPanels(server, Session(self.robot), self.lessons)
            with self._views_lock:
                self.views["shared"] = self.shared_panels.shared_view
            server.on_client_connect(self._connect_shared)
            server.on_client_disconnect(self._disconnect_shared)
        elif self.shared:
            self._add_view("shared", server, Session(self.robot))
        else:
            server.on_client_connect(self._connect)
            server.on_client_disconnect(self._disconnect)
        self._thread = threading.Thread(target=self._run, name="vpp-ticker", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the ticker and the server (its port is free when this returns)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._rebuilder.shutdown(wait=True, cancel_futures=True)
        if self.server is not None:
            guard.unguard(self.server)
            self.server.stop()
        with self._views_lock:
            self.views.clear()
        self.lessons.stop()

    @property
    def url(self) -> str:
        assert self.server is not None
        host = browser_host(self.host)
        return f"http://{host}:{self.server.get_port()}"

    @property
    def sessions(self) -> dict[ViewKey, Session]:
        with self._views_lock:
            return {key: view.session for key, view in self.views.items()}

    # ------------------------------------------------------------------ clients
    def _add_view(self, key: ViewKey, scope: viser.ViserServer | viser.ClientHandle, session: Session) -> None:
        assert self.server is not None  # started
        view = View(scope, session, self.server, self.lessons)
        with self._views_lock:
            self.views[key] = view

    def _connect(self, client: viser.ClientHandle) -> None:
        try:
            self._add_view(client.client_id, client, Session(self.robot))
            # A tab that closed while its view was being built: its disconnect callback found no view to drop.
            # viser forgets a client before it calls the disconnect callbacks, so checking after the add is enough.
            assert self.server is not None
            if client.client_id not in self.server.get_clients():
                self._disconnect(client)
        except Exception as exc:  # a tab that closed while being built, or a view that cannot be built
            log.error("building the view of client %s failed: %s: %s", client.client_id, type(exc).__name__, str(exc)[:300])
            tell(client, "building this page's simulation failed", exc)

    def room(self) -> float:
        """The share of this worker's wall clock its ticker leaves for the tabs' edits: BUDGET less what the sessions'
        ticks take at real time (negative when they need more: the edits keep their floor, app.serve.budget)."""
        return BUDGET - self.demand

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._views_lock:
            self.views.pop(client.client_id, None)
        # its cost and credit are forgotten by the ticker, the one thread that writes them (a pop here
        # could change a dict the ticker is iterating)

    def _charge(self, client_id: int, seconds: float) -> None:
        """The guard's report: a callback of this tab took ``seconds`` of CPU (added to its session's next cost sample).
        Shared, it is its address's alone (app.serve.budget): never the shared session's, which is every tab's."""
        if self.shared:
            return
        with self._debt_lock:
            self._debt[client_id] = self._debt.get(client_id, 0.0) + seconds

    # ------------------------------------------------------------------ shared, with a teacher
    def is_teacher(self, client_id: int) -> bool:
        """True iff this tab's websocket request carries the teacher key (the front adds it; workers listen on loopback)."""
        assert self.server is not None and self.teacher_key is not None
        seen = vp.request_headers(self.server, client_id)
        if seen is None:
            return False
        headers, peer = seen
        given = str(headers.get(TEACHER_HEADER) or "")
        local = bool(peer) and str(peer[0]) in ("127.0.0.1", "::1")
        return local and hmac.compare_digest(given.encode(), self.teacher_key.encode())

    def _read_only(self, client_id: int) -> bool:
        return self.shared_panels is None or client_id not in self.shared_panels.teachers

    def _connect_shared(self, client: viser.ClientHandle) -> None:
        """A tab of the shared demonstrator: its own panel (the teacher's drives; a watcher's is read-only)."""
        panels = self.shared_panels
        assert panels is not None and self.server is not None
        try:
            panels.connect(client, teacher=self.is_teacher(client.client_id))
            if client.client_id not in self.server.get_clients():
                self._disconnect_shared(client)
        except Exception as exc:
            log.error("building the panel of client %s failed: %s: %s", client.client_id, type(exc).__name__, str(exc)[:300])
            tell(client, "building this page's panel failed", exc)

    def _disconnect_shared(self, client: viser.ClientHandle) -> None:
        if self.shared_panels is not None:
            self.shared_panels.disconnect(client.client_id)

    # ------------------------------------------------------------------ ticker
    def _run(self) -> None:
        next_tick = time.perf_counter()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            try:
                with vp.wakeups_batched():  # the server's loop woken once for this tick's messages, not once per tab
                    self._tick_all()
            except Exception:  # the ticker must outlive any one fault: every tab of this process depends on it
                log.exception("a tick failed; the ticker goes on")
            self.ticks += 1
            self.tick_seconds += time.perf_counter() - t0
            self._write_heartbeat()
            next_tick += self.period
            now = time.perf_counter()
            if next_tick < now - self.period:  # more than a tick behind: skip the missed ticks, do not burst
                next_tick = now
            # a tick that ran late is followed by the next one at once (the grid is kept), so an
            # occasional slow tick (a rebuild, a core taken by another process) costs no frame
            self._stop.wait(max(next_tick - now, 0.0))

    def _write_heartbeat(self) -> None:
        """The time of this tick (CLOCK_MONOTONIC, the same in every process) for the front's /healthz tick lag."""
        now = time.monotonic()
        if self._heartbeat is not None and now - self._beat >= HEARTBEAT_EVERY_S:
            self._beat = now
            try:
                os.pwrite(self._heartbeat, f"{now:.3f}".ljust(24).encode(), 0)
            except OSError:
                pass

    def _tick_all(self) -> None:
        """One tick: every session advanced and published, at the speed the fair share allows it."""
        with self._views_lock:
            views = list(self.views.items())
        if len(self.cost) > len(views) or len(self._credit) > len(views):  # a tab closed: forget it
            live = {key for key, _ in views}
            self.cost = {k: c for k, c in self.cost.items() if k in live}
            self._credit = {k: c for k, c in self._credit.items() if k in live}
        costs = {key: self.cost.get(key, 0.0) for key, _ in views}
        factors = fair_share(costs, BUDGET)
        self.factor, self.demand = factors, sum(costs.values())
        for key, view in views:
            if key in self._rebuilding:  # its rebuild runs in the rebuild thread
                continue
            f = factors[key]
            if f < 1.0:  # slowed: ticked on a fraction f of the ticks
                credit = self._credit.get(key, 0.0) + f
                self._credit[key] = credit - 1.0 if credit >= 1.0 else credit
                if credit < 1.0:
                    continue
            if view.stale:  # a new task: rebuilt beside the ticker
                self._rebuilding.add(key)
                self._rebuilder.submit(self._rebuild, key, view, f)
                continue
            self._tick(key, view, f)

    def _rebuild(self, key: ViewKey, view: View, factor: float) -> None:
        """A view whose task changed (robot, comparison, target...): its tick (a scene rebuild, up to a second of CPU
        for an arm with meshes) in a thread of its own, so that the ticker goes on publishing the other sessions."""
        try:
            self._tick(key, view, factor, offloaded=True)
        except Exception:
            log.exception("a rebuild failed")
        finally:
            self._rebuilding.discard(key)

    def _tick(self, key: ViewKey, view: View, factor: float = 1.0, offloaded: bool = False) -> None:
        """Advance one session by factor times the wall clock since its last advance (at most CATCH_UP_S), and publish it."""
        now, cpu0 = time.perf_counter(), time.thread_time()  # CPU for a rebuild's thread, wall for the ticker (BUDGET)
        wall = now - view.last_advance
        try:
            fault = view.session.advance(wall * min(factor, 1.0))
            view.last_advance = now
            view.publish(fault)
            if self.shared_panels is not None and key == "shared":
                self.shared_panels.settle()
        except Exception as exc:
            if key == "shared":  # every tab's view: it is never dropped, the next tick publishes it again
                self.shared_failures += 1
                self._log_once("shared", "publishing the shared view failed (retried): %s: %s", type(exc).__name__, str(exc)[:200])
                view.last_advance = now
                return
            log.error("session %s failed; dropping its view: %s: %s", key, type(exc).__name__, str(exc)[:300])
            with self._views_lock:
                if self.views.get(key) is view and key != "shared":
                    self.views.pop(key, None)
            tell(view.scope, "this page's simulation stopped", exc)
            return
        spent = time.thread_time() - cpu0 if offloaded else time.perf_counter() - now
        if offloaded:  # the ticker owns the cost table: this tick's cost is charged as a debt, taken at the next tick
            with self._debt_lock:
                self._debt[key] = self._debt.get(key, 0.0) + spent
            return
        if self._debt:
            with self._debt_lock:
                spent += self._debt.pop(key, 0.0)
        # per wall second of the real time it was given; a tick costs at least one period (a tick just after
        # the session was made must not look like an infinite cost)
        advanced = max(min(wall * min(factor, 1.0), CATCH_UP_S), self.period)
        sample = spent / advanced
        self.cost[key] = (1.0 - COST_SMOOTHING) * self.cost.get(key, 0.0) + COST_SMOOTHING * sample


def _warm_every_robot() -> None:
    """Every robot's meshes into the caches, and its task's facts (the first rebuild of a robot costs no more than the next)."""
    for name in robot_names():
        try:
            robot = fresh_robot(name)
            warm_meshes(robot.visual_model)
            Session(name).snapshot()
        except Exception:  # a robot that cannot load says so when a tab asks for it
            log.exception("warming robot %r failed", name)


def fair_share(cost: dict[K, float], budget: float) -> dict[K, float]:
    """Speed factor per session (1 = real time) so that the factored costs sum to at most ``budget``.

    Max-min fairness: sessions costing less than an equal share of what is left run in real time;
    the others all get the same cost cap (water filling).
    """
    factors = dict.fromkeys(cost, 1.0)
    if sum(cost.values()) <= budget:
        return factors
    left, order = budget, sorted(cost, key=cost.__getitem__)
    for i, key in enumerate(order):
        share = left / (len(order) - i)
        if cost[key] <= share:
            left -= cost[key]
            continue
        for k in order[i:]:
            factors[k] = max(MIN_FACTOR, share / cost[k])
        break
    return factors


def tell(scope: viser.ViserServer | viser.ClientHandle, what: str, exc: BaseException) -> None:
    """Say in the page (a note in the panel and a notification) why its view is gone or was never built."""
    text = f"{what}: {type(exc).__name__}: {str(exc)[:300]}"
    clients = [scope] if isinstance(scope, viser.ClientHandle) else list(scope.get_clients().values())
    try:
        scope.gui.add_markdown(f"**{text}**  \nReload the page to start a new session.")
        for client in clients:
            client.add_notification("the simulation stopped", text, auto_close_seconds=None, color="red")
    except Exception:  # the tab is gone
        pass
