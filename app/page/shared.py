"""One view for every tab of a shared demonstrator with a teacher: a panel per tab, one of which drives.

The server (app.serve.server) says which tab is the teacher's (its websocket carries the front's key); this
module does what that means for the page:

- every tab gets a Panel of its own on its own GUI, beside the one Readouts (plots and readout) on the
  server's GUI that every tab shows;
- the view calls its panel through :class:`PanelFanOut`, which stands for every tab's panel: each call reaches
  each panel, and the last call of each kind is replayed to a panel that joins later;
- the teacher's values are mirrored: each value the driving panel takes (set by the teacher, or by the panel
  itself) is set, without acting on it, on every other panel, and on a panel that joins later;
- a watcher's widgets are shown read-only (:class:`ReadOnly`): disabled, its button groups hidden, but for
  the widgets marked ``Role.WATCHER`` where they are made (app.page.roles); the guard refuses what a watcher
  sends anyway.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterable
from typing import Any

import viser

from app.live.session import Session, Snapshot
from app.page.panel import LessonMenu, Panel, PanelShows, Readouts
from app.page.roles import Role, role_of
from app.page.view import View
from viewer import viser_private as vp

log = logging.getLogger("vpp-app")

TEACHER_NOTE = "**You drive this demonstrator** (teacher)."
WATCHER_NOTE = "_You are watching: the teacher drives this demonstrator._"


class PanelFanOut:
    """Stands for the panels of every tab of a shared view (a :class:`~app.page.panel.PanelShows`): a call reaches
    each, and the last call of each method is remembered, so that a panel added later is brought up to date."""

    def __init__(self) -> None:
        self._members: dict[int, tuple[PanelShows, Callable[[], None] | None]] = {}  # key -> (panel, called after fanned calls)
        self._last: dict[str, Callable[[PanelShows], None]] = {}  # method -> its last call, in the order of their last use
        self._lock = threading.RLock()
        self._unsettled = False  # something was fanned since the last settle

    def add(self, key: int, member: PanelShows, after: Callable[[], None] | None = None) -> None:
        with self._lock:
            for call in list(self._last.values()):
                call(member)
            if after is not None:
                after()
            self._members[key] = (member, after)

    def remove(self, key: int) -> None:
        with self._lock:
            self._members.pop(key, None)

    def __len__(self) -> int:
        return len(self._members)

    def _fan(self, name: str, call: Callable[[PanelShows], None]) -> None:
        with self._lock:
            self._last.pop(name, None)
            self._last[name] = call
            for member, _after in list(self._members.values()):
                try:
                    call(member)
                except Exception as exc:  # one tab that closed must not stop the others
                    log.debug("a panel of the shared view failed: %s", exc)
            self._unsettled = True

    def settle(self) -> None:
        """Run each member's ``after`` (a watcher's widgets shown read-only again) once, if anything was fanned since
        the last time: the ticker calls it after each publish, not after each of a frame's calls."""
        with self._lock:
            if not self._unsettled:
                return
            self._unsettled = False
            for _member, after in list(self._members.values()):
                if after is not None:
                    try:
                        after()
                    except Exception as exc:
                        log.debug("a panel of the shared view failed: %s", exc)

    # ------------------------------------------------------------------ what a view calls on its panel
    def show_status(self, snap: Snapshot) -> None:
        self._fan("show_status", lambda p: p.show_status(snap))

    def show_playing(self, playing: bool, span: tuple[float, float] | None) -> None:
        self._fan("show_playing", lambda p: p.show_playing(playing, span))

    def show_caption(self, snap: Snapshot) -> None:
        self._fan("show_caption", lambda p: p.show_caption(snap))

    def show_compare(self, compare: str | None) -> None:
        self._fan("show_compare", lambda p: p.show_compare(compare))


class ReadOnly:
    """A watcher's widgets shown read-only (:func:`read_only_widgets`), again whenever its panel has new ones (a
    watcher's Panel enables nothing by itself: its widgets change only when some are made)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.gui, self.seen = gui, frozenset[int]()

    def __call__(self) -> None:
        handles = vp.gui_input_handles(self.gui)
        ids = frozenset(map(id, handles))
        if ids != self.seen:
            read_only_widgets(handles)
            self.seen = ids


def read_only_widgets(handles: Iterable[vp.InputHandle]) -> None:
    """Show a watcher's widgets disabled, its button groups (run, Push) hidden, but those marked ``Role.WATCHER``
    (its download and lesson link); the guard refuses what it sends anyway."""
    for handle in handles:
        if Role.WATCHER in role_of(handle):
            continue
        state = vp.widget_state(handle)
        if hasattr(state.props, "options") and state.is_button:  # a button group cannot be disabled: hidden
            if handle.visible:
                handle.visible = False
        elif not handle.disabled:
            handle.disabled = True


class SharedPanels:
    """The tabs' panels of one shared view (made with :meth:`view`); the teacher's drive, the others follow."""

    def __init__(self, server: viser.ViserServer, session: Session, lessons: LessonMenu | None) -> None:
        self.server, self.lessons = server, lessons
        self.fan_out = PanelFanOut()
        self.readouts = Readouts(server.gui)  # the plots and readout: one, on every tab, drawn once a frame
        self.shared_view = View(server, session, server, lessons, panel=self.fan_out, readouts=self.readouts)
        self.teachers: set[int] = set()  # client ids of the tabs that drive
        self._mirror: dict[str, object] = {}  # label -> the driving panel's last value
        self._panels: dict[int, tuple[Panel, dict[str, Any]]] = {}  # tab -> its panel, its inputs by label

    def connect(self, client: viser.ClientHandle, teacher: bool) -> None:
        """A tab's own panel: the teacher's drives (its values mirrored to the others), a watcher's is read-only and
        shows the teacher's values."""
        view = self.shared_view
        client.gui.add_markdown(TEACHER_NOTE if teacher else WATCHER_NOTE, order=-100.0)
        panel = Panel(client.gui, view.session, view.notify, view.download, self.lessons, read_only=not teacher, readouts=self.readouts)
        # untyped: mypy does not see viser's ``value`` setter (viser defines it apart from its getter)
        inputs: dict[str, Any] = {
            vp.widget_state(h).props.label: h for h in vp.gui_input_handles(client.gui) if not vp.widget_state(h).is_button
        }
        with panel.quiet():
            for label, value in list(self._mirror.items()):
                if label in inputs:
                    inputs[label].value = value
        if teacher:
            for label, handle in inputs.items():
                handle.on_update(lambda e, label=label, handle=handle: self._mirror_value(label, handle.value))
            self.teachers.add(client.client_id)
            view.driver = client
            self.fan_out.add(client.client_id, panel)
        else:
            self.fan_out.add(client.client_id, panel, after=ReadOnly(client.gui))
        self._panels[client.client_id] = (panel, inputs)

    def _mirror_value(self, label: str, value: object) -> None:
        """A value of the driving panel (set by the teacher, or by the panel itself): every other panel follows it."""
        self._mirror[label] = value
        for cid, (panel, inputs) in list(self._panels.items()):
            handle = inputs.get(label)
            if cid in self.teachers or handle is None or handle.value == value:
                continue
            with panel.quiet():
                try:
                    handle.value = value
                except Exception:  # a tab that closed meanwhile
                    pass

    def disconnect(self, client_id: int) -> None:
        self.teachers.discard(client_id)
        self._panels.pop(client_id, None)
        self.fan_out.remove(client_id)
        driver = self.shared_view.driver
        if driver is not None and driver.client_id == client_id:
            self.shared_view.driver = None

    def settle(self) -> None:
        """After each publish of the shared view: the watchers' widgets read-only again, if any changed."""
        self.fan_out.settle()
