"""The control panel of one view, and the docked panel of plots beside the scene.

Layout (viser's docked panels): the control panel is docked right with the
common path on top (run, Push, scenario, controller and comparison, k, ks,
Kv, ρ∞); the rarely used settings are in tabs below it (funnel, pushes,
task, record, lessons). The plots are a panel of their own docked left, so
the scene, x(t), V(x) and the Push buttons are all on screen at once. On a
phone viser shows both as sections of its bottom sheet.

Every edit goes through :meth:`Panel._bind`: the session applies it (vpp
validates it); a refused value is reported in a notification and the widget
goes back to its last good value. Slider bounds are the physically sensible
ranges below; values outside a slider's bounds are refused too.

What a widget means to the guard (costly; usable by a watcher) is marked where
the widget is made (app.page.roles), not read from its label.
"""

from __future__ import annotations

import contextlib
import html
import threading
from collections.abc import Callable, Iterator
from typing import Any, Protocol

import viser

from app.live import costs
from app.live.lane import law_label
from app.live.scenarios import SCENARIO_LABELS
from app.live.session import Session, Snapshot
from app.page.plots import PhonePlot, Plots
from app.page.real_arm import RealArmFolder
from app.page.replay import download_csv, save_in_background
from app.page.roles import Role, mark
from viewer.style import PROJECTOR, PROJECTOR_LABEL, configure, style_html
from vpp.columns import RHO
from vpp.controllers import VPPGains
from vpp.errors import InvalidParameter, VppError
from vpp.laws import LAWS
from vpp.performance import Performance
from vpp.robot import robot_names

Download = Callable[["viser.ClientHandle | None", str, bytes], None]  # (client or None, file name, content)
Notify = Callable[[str, str, "viser.ClientHandle | None"], None]  # (title, body, client or None)


SPEED = "speed [×]"
"""The speed slider's label (scripted tabs in the tests and benchmarks find it by it)."""


class LessonMenu(Protocol):
    """The lessons the panel's Lessons tab offers (the server layer provides one: app.serve.lessons).

    A menu whose pages are served under one path of the app's own port (app.serve.lessons.LessonLinks) has a
    ``route`` attribute ("/lessons/": lesson n at route + "n/"); the panel then links every lesson from its top
    line at once. Without one, a lesson's link is known once :meth:`open` has started its page.
    """

    lessons: dict[int, dict[str, Any]]  # number -> lessons.catalog() entry

    def title(self, n: int) -> str: ...

    def open(self, n: int) -> str:
        """The URL of lesson n's page (may block while it starts; ValueError for no such lesson)."""
        ...


class PanelShows(Protocol):
    """What a view shows through its panel each frame: a :class:`Panel`, or (a shared view) every tab's panel at
    once (app.page.shared.PanelFanOut)."""

    def show_status(self, snap: Snapshot) -> None: ...

    def show_playing(self, playing: bool, span: tuple[float, float] | None) -> None: ...

    def show_caption(self, snap: Snapshot) -> None: ...

    def show_compare(self, compare: str | None) -> None: ...


# name: (label with its unit, min, max, step, hint); defaults are the paper's (VPPGains, Performance)
GAIN_SLIDERS = {
    "k": ("k [m/s]", 0.02, 2.0, 0.01, "field gain k of (31); Theorem 1 admits Δ ≤ πk/4"),
    "ks": ("ks [1/s]", 0.5, 50.0, 0.5, "proportional gain ks of (31)"),
    "kv": ("Kv [N s/m]", 1.0, 200.0, 1.0, "damping gain Kv of (32)"),
}
FUNNEL_SLIDERS = {  # ρ in its display unit (vpp.columns.RHO), as in the readout and the plots (MM converts)
    "rho_inf": (f"ρ∞ [{RHO.unit}]", 0.2, 10.0, 0.1, "steady funnel half-width ρ∞ of (3)"),
    "rho0": (f"ρ0 [{RHO.unit}]", 2.0, 100.0, 1.0, "ρ(0) of (3); must exceed ρ∞"),
    "l": ("l [1/s]", 1.0, 100.0, 1.0, "funnel decay rate l of (3)"),
}
MM = {"rho_inf": RHO.scale, "rho0": RHO.scale, "l": 1.0}
"""A funnel slider's value per unit of vpp's (Performance: metres): the sliders show ρ as the plots do."""
PUSHES = {
    "+x": (1.0, 0.0, 0.0),
    "−x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "−y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "−z": (0.0, 0.0, -1.0),
}
CONTROLLERS: dict[str, str] = {entry.label: name for name, entry in LAWS.items()}
"""The controller menu: label (vpp.laws, the one table of labels) -> law name, in the registry's menu order."""
COMPARE_WITH = {lab: name for lab, name in CONTROLLERS.items() if name != "vpp"}
"""The laws the comparison offers."""
PANEL_TITLE = "vpp · live demonstrator"
"""The control panel's title (short enough for its title bar)."""
CONTROL_WIDTH = 330
"""Width of the docked control panel [px]."""
PLOTS_WIDTH = 420
"""Width of the docked plots panel [px]."""
PROJECTOR_ROOM = 1.1
"""The projector option widens the control panel this much beyond its text's scale: the six Push buttons keep one row."""
COSTLY, WATCHER = Role.COSTLY, Role.WATCHER
"""What a widget means to the guard (app.page.roles), given where it is made below."""


def new_tab_link(url: str, text: str, name: str = "") -> str:
    """A link that opens in a new tab (the demonstrator's own session stays in this one); ``name``: what a screen
    reader says for it, if its text alone does not say it (a lesson's bare number)."""
    safe = url.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
    label = f' aria-label="{html.escape(name)} (new tab)"' if name else ""
    return f'<a href="{safe}" target="_blank" rel="noopener"{label}>{text}</a>'


def _keyword(setter: Callable[..., object], name: str) -> Callable[[object], object]:
    """value -> setter(name=value)."""
    return lambda value: setter(**{name: value})


def _choice(options: dict[str, str], label: str, what: str) -> str:
    """options[label], or InvalidParameter naming the choices (a forged message can send any string)."""
    if label not in options:
        raise InvalidParameter(f"{what} must be one of {', '.join(options)}, got {label!r}")
    return options[label]


def _within(handle: Any, value: Any) -> Any:
    """The value, if inside the slider's own [min, max] (a browser cannot send more, a forged message can)."""
    lo, hi = getattr(handle, "min", None), getattr(handle, "max", None)
    if isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and not lo <= float(value) <= hi:
        raise InvalidParameter(f"{handle.label} must be between {lo:g} and {hi:g}, got {float(value):g}")
    return value


class Readouts:
    """The docked panel beside the controls: the plots, the measured response and the theory readout.

    One per tab; a shared demonstrator with a teacher has one on the server's GUI, which every tab shows and
    the view draws once a frame (each tab keeps a control panel of its own).
    """

    def __init__(self, gui: viser.GuiApi, own: bool = False) -> None:
        """``own``: the readouts of one tab (the projector option may resize them), not every tab's (shared)."""
        self.own = own
        self.panel = gui.add_panel()
        self.tab = self.panel.add_tab("Plots")
        with self.tab:
            self.plots = Plots(gui, None)
            self.response = gui.add_markdown("", order=3.0)
            self.readout = gui.add_markdown("", order=6.0)
        self.panel.dock_left()
        self.panel.set_width(PLOTS_WIDTH)

    def rebuild_plots(self, twin: str | None) -> None:
        """The plots with (or without) the comparison's dashed series."""
        with self.tab:
            self.plots.build(twin)


DRAG_HINT = "<small>…or drag an arrow at the hand: a spring pulls the arm (its stiffness: Push tab), and the run plays.</small>"
"""The line under the Push buttons: how to pull the arm with the drag gizmo."""


class Panel:
    """Widgets of one view (on a ViserServer's gui in shared mode, else on one client's)."""

    def __init__(
        self,
        gui: Any,  # untyped: mypy reads viser's widget ``value`` as read-only (its setter is defined apart from its getter)
        session: Session,
        notify: Notify,
        download: Download,
        lessons: LessonMenu | None = None,
        read_only: bool = False,
        readouts: Readouts | None = None,
    ) -> None:
        """``read_only``: a watcher's panel (of a shared demonstrator): what this panel enables by itself (the
        timeline while paused) stays disabled. ``readouts``: the docked plots and readout it sits beside (by
        default its own, on ``gui``)."""
        self.session = session
        self.read_only = read_only
        self._notify = notify
        self._quiet = threading.local()
        g0, f0 = VPPGains(), Performance()

        gui.main_panel.dock_right()
        gui.main_panel.set_width(CONTROL_WIDTH)
        configure(gui)  # viser's theme: contrast, no logo image (viewer.style.THEME)
        gui.set_panel_label(PANEL_TITLE)
        self.readouts = readouts if readouts is not None else Readouts(gui, own=True)
        self.lessons = lessons

        # ---------------------------------------------------------- common path, on top
        self.style = gui.add_html(style_html(PANEL_TITLE, first="run"))
        self.status = gui.add_markdown("")
        # no hints on the two button groups: a tooltip stays up after a click, over the status line
        self.run = gui.add_button_group("run", ("Pause", "Step", "Reset"))
        self.run.on_click(lambda e: self._run_button(e.target.value))
        self.push = gui.add_button_group("Push", tuple(PUSHES))
        self.push.on_click(lambda e: self._guarded("push", lambda: session.push(PUSHES[e.target.value]), e.client))
        self.drag_hint = gui.add_markdown(DRAG_HINT)  # the gizmo cannot show a hint on hover (viser's scene has no hover)
        self.phone_plot = PhonePlot(gui)
        # the lessons' links after the run and Push buttons (and a phone's plot): those are the first Tab stops after the
        # panel's title
        self.lessons_line = gui.add_markdown(self._lessons_line(None)) if lessons is not None else None
        self.on_scale: Callable[[float], None] | None = None  # the view's scene labels follow the projector option
        self._gui = gui
        # on top (not in a tab: viser draws a tab's widgets only once it is opened, and the page's script turns the
        # option on from the address or the tab's memory as soon as the page is drawn)
        self.projector = gui.add_checkbox(
            PROJECTOR_LABEL, initial_value=False,
            hint="larger text in the panel, the plots and the scene, for the back row (this tab remembers it; "
            "or open the page with ?projector=1)",
        )  # fmt: skip
        self.projector.on_update(lambda e: None if self._is_quiet() else self._set_projector(bool(self.projector.value)))
        self.amplitude = gui.add_slider("pulse amplitude [N]", min=0.0, max=100.0, step=1.0, initial_value=session.pulse_amplitude)
        self._bind(self.amplitude, lambda v: session.set_push(amplitude=v))
        self.scenario = gui.add_dropdown("scenario", tuple(SCENARIO_LABELS), hint="the paper's experiments: restart and run one")
        self.scenario_run = mark(
            gui.add_button("Run scenario", hint="restart the run and perform the experiment at the paper's instants"), COSTLY
        )
        self.scenario_run.on_click(lambda e: self._run_scenario(e.client))
        self.caption = gui.add_markdown("")
        self.controller = mark(gui.add_dropdown("controller", tuple(CONTROLLERS), initial_value="VPP (proposed)"), COSTLY)
        self._bind(self.controller, self._set_controller)
        self.compare = mark(
            gui.add_checkbox("Compare", initial_value=False, hint="a second, translucent arm runs another law beside it"), COSTLY
        )
        self.compare_with = mark(gui.add_dropdown("compare with", tuple(COMPARE_WITH), initial_value="stiff impedance"), COSTLY)
        self._bind(self.compare, lambda v: self._set_compare())
        self._bind(self.compare_with, lambda v: self._set_compare())
        for name, (label, lo, hi, step_, hint) in GAIN_SLIDERS.items():
            s = gui.add_slider(label, min=lo, max=hi, step=step_, initial_value=getattr(g0, name), hint=hint)
            self._bind(s, _keyword(session.set_gains, name))
            setattr(self, f"gain_{name}", s)
        self._funnel_slider(gui, "rho_inf", f0)

        # ---------------------------------------------------------- rarely used, in tabs
        tabs = gui.add_tab_group()
        with tabs.add_tab("Funnel"):
            self._funnel_slider(gui, "rho0", f0)
            self._funnel_slider(gui, "l", f0)
        with tabs.add_tab("Push"):
            self.width = gui.add_slider("pulse duration [s]", min=0.02, max=1.0, step=0.01, initial_value=session.pulse_width)
            self._bind(self.width, lambda v: session.set_push(width=v))
            self.direction = gui.add_vector3("pulse direction", initial_value=(1.0, 1.0, 1.0), step=0.1)
            along = gui.add_button("Push along direction")
            along.on_click(lambda e: self._guarded("push", lambda: session.push(self.direction.value), e.client))
            obstacle = gui.add_button("Spring obstacle", hint="1000 N/m for 0.5 s across the desired motion, from now")
            obstacle.on_click(lambda e: self._guarded("obstacle", session.add_obstacle, e.client))
            self.stiffness = gui.add_slider("drag stiffness [N/m]", min=10.0, max=2000.0, step=10.0, initial_value=session.drag_stiffness,
                                            hint="drag the gizmo at the end effector: a spring pulls the arm")  # fmt: skip
            self._bind(self.stiffness, session.set_drag_stiffness)
        with tabs.add_tab("Task"):
            self.robot = mark(gui.add_dropdown("robot", tuple(robot_names()), initial_value=session.robot_name), COSTLY)
            self.target = mark(gui.add_vector3("target p_df [m]", initial_value=session.target, step=0.001,
                                               hint="end of the quintic (restarts the run); refused if out of reach"), COSTLY)  # fmt: skip
            self._bind(self.robot, self._set_robot)
            self._bind(self.target, session.set_target)
            self.loop = mark(
                gui.add_checkbox("loop trajectory", initial_value=session.loop, hint="out and back forever (restarts the run)"), COSTLY
            )
            self._bind(self.loop, session.set_loop)
            self.speed = gui.add_slider(SPEED, min=0.1, max=2.0, step=0.1, initial_value=1.0, hint="simulated seconds per second")
            self._bind(self.speed, session.set_speed)
            self.delay = gui.add_slider("delay [s]", min=0.0, max=0.5, step=0.001, initial_value=session.delay,
                                        hint="switched impedance: time from contact to the compliant gains [s]")  # fmt: skip
            self._bind(self.delay, lambda v: session.set_controller(session.controller_name, v))
        with tabs.add_tab("Record"):
            self.csv = csv = mark(
                gui.add_button("Download CSV", hint="the last 30 s at 100 Hz; with Compare on, the comparison beside it (cmp_ columns)"),
                COSTLY | WATCHER,  # ~45 ms and 0.9 MB a click: one costly action a second, one file in flight per address
            )
            csv.on_click(lambda e: self._download_csv(e.client, download))
            self.replay = mark(
                gui.add_button("Save replay", hint="the recording (both arms with Compare on) as a 3D replay that plays offline"),
                COSTLY | WATCHER,  # a watcher may take a replay too; at most one costly action a second, as any
            )
            self.replay.on_click(lambda e: self._save_replay(e.client, download))
            self.timeline = gui.add_slider("timeline [s]", min=0.0, max=1.0, step=0.01, initial_value=1.0, disabled=True,
                                           hint="pause, then scrub the last 30 s")  # fmt: skip
            self.timeline.on_update(lambda e: None if self._is_quiet() else session.scrub(self.timeline.value))

        self.real_arm = RealArmFolder(gui, session, self._bind, self.quiet)  # closed by default

        if lessons is not None:
            route = self._route()
            with tabs.add_tab("Lessons"):
                gui.add_markdown(
                    "The paper's theorems step by step, each lesson a page of its own in a new tab "
                    "(text, live widgets, and a headless check):  \n"
                    + "  \n".join(
                        f"{n}. " + (new_tab_link(f"{route}{n}/", c["title"]) if route else c["title"])
                        for n, c in sorted(lessons.lessons.items())
                    )
                )
                self.lesson_choice = mark(gui.add_dropdown("lesson", options=[lessons.title(n) for n in sorted(lessons.lessons)]), WATCHER)
                self.lesson_open = mark(gui.add_button("Open lesson", hint="start the lesson's page (once) and show its link"), WATCHER)
                self.lesson_link = gui.add_markdown("")
                self.lesson_open.on_click(lambda e: self._open_lesson(e.client))

    def _download_csv(self, client: viser.ClientHandle | None, download: Download) -> None:
        """The recording's CSV at the click, through the exports' gate (app.page.replay: one file in flight per address)."""
        download_csv(client, self.session, lambda name, data: download(client, name, data), self._refused_export(client))

    def _refused_export(self, client: viser.ClientHandle | None) -> Callable[[str], None]:
        return lambda why: self._notify("download: wait", why, client)

    def _save_replay(self, client: viser.ClientHandle | None, download: Download) -> None:
        """Build the replay of the session's recording in a thread of its own (app.page.replay), then download it."""
        self.replay.disabled = True
        save_in_background(
            self.session,
            send=lambda name, data: download(client, name, data),
            failed=lambda message: self._notify("replay: failed", message, client),
            done=lambda: setattr(self.replay, "disabled", False),
            client=client,
            refused=self._refused_export(client),
        )

    def _route(self) -> str | None:
        """The path the lesson pages are served under on this page's own port, None if each is started first."""
        route = getattr(self.lessons, "route", None)
        return route if isinstance(route, str) else None

    def _lessons_line(self, opened: tuple[int, str] | None) -> str:
        """The top line: every lesson linked (in a new tab) when their path is known, else a pointer to the
        Lessons tab (and the lesson last opened there)."""
        assert self.lessons is not None
        route = self._route()
        if route is not None:
            links = " · ".join(new_tab_link(f"{route}{n}/", str(n), self.lessons.title(n)) for n in sorted(self.lessons.lessons))
            return f"**Lessons ↗** {links} (each in a new tab; titles in the Lessons tab)"
        head = "**Lessons ↗** the theorems step by step: pick one in the Lessons tab below (it opens in a new tab)"
        if opened is not None:
            head += f"; {new_tab_link(opened[1], self.lessons.title(opened[0]) + ' ↗')}"
        return head

    def _funnel_slider(self, gui: viser.GuiApi, name: str, f0: Performance) -> None:
        label, lo, hi, step_, hint = FUNNEL_SLIDERS[name]
        per = MM[name]
        s = gui.add_slider(label, min=lo, max=hi, step=step_, initial_value=round(getattr(f0, name) * per, 6), hint=hint)
        self._bind(s, lambda v: self._set_funnel(name, float(v) / per))
        setattr(self, f"funnel_{name}", s)

    def _set_funnel(self, name: str, value: float) -> None:
        """One funnel parameter (vpp's unit: metres for ρ), refused in the page's words and units (ρ in mm) when
        it would make no funnel: vpp's own message names its fields in metres."""
        perf = self.session.performance
        rho_inf = value if name == "rho_inf" else perf.rho_inf
        rho0 = value if name == "rho0" else perf.rho0
        if rho_inf >= rho0:
            raise InvalidParameter(
                f"ρ∞ = {RHO.text(rho_inf)} must be below ρ0 = {RHO.text(rho0)}: the funnel shrinks from ρ0 at t = 0 to ρ∞"
            )
        self.session.set_performance(**{name: value})

    def _set_projector(self, on: bool) -> None:
        """The projector option: the page's text PROJECTOR times larger (the style sheet), the panel wider by as much,
        the plots' axis fonts and the scene's labels with it."""
        scale = PROJECTOR if on else 1.0
        self.style.content = style_html(PANEL_TITLE, first="run", scale=scale)
        self._gui.main_panel.set_width(int(CONTROL_WIDTH * scale * PROJECTOR_ROOM))
        if self.readouts.own:  # a shared view's plots are every tab's: their size stays
            self.readouts.panel.set_width(int(PLOTS_WIDTH * scale))
            self.readouts.plots.scale = scale
            self.readouts.rebuild_plots(self.readouts.plots.twin)
        if self.on_scale is not None:
            self.on_scale(scale)

    def _open_lesson(self, client: viser.ClientHandle | None) -> None:
        """Start the chosen lesson's page in the background; show its link when it listens."""
        launcher = self.lessons
        assert launcher is not None
        n = int(str(self.lesson_choice.value).split(":")[0].split()[-1])
        self.lesson_open.disabled = True
        self.lesson_link.content = f"starting {launcher.title(n)} ..."
        payer = costs.payer()  # the tab that asked: the start's CPU is its address's

        def work() -> None:
            try:
                url = launcher.open(n)
            except Exception as exc:  # a lesson that cannot start must not break the app
                self.lesson_link.content = ""
                self._notify("lesson: refused", f"{launcher.title(n)}: {exc}", client)
            else:
                self.lesson_link.content = f"**{launcher.title(n)}** (a new tab): {new_tab_link(url, url)}"
                if self.lessons_line is not None:
                    self.lessons_line.content = self._lessons_line((n, url))
            finally:
                self.lesson_open.disabled = False

        threading.Thread(target=costs.charged, args=(payer, work), name=f"vpp-lesson-{n}", daemon=True).start()

    # ------------------------------------------------------------------ binding
    @contextlib.contextmanager
    def quiet(self) -> Iterator[None]:
        """Set widget values from the server without acting on them."""
        self._quiet.on = True
        try:
            yield
        finally:
            self._quiet.on = False

    def _is_quiet(self) -> bool:
        return bool(getattr(self._quiet, "on", False))

    def _bind(self, handle: Any, apply: Callable[[Any], object]) -> None:
        good = {"value": handle.value}

        def on_update(event: viser.GuiEvent[Any]) -> None:
            if self._is_quiet():
                return
            value = handle.value
            if self._guarded(handle.label, lambda: apply(_within(handle, value)), event.client):
                good["value"] = value
            else:
                with self.quiet():
                    handle.value = good["value"]

        handle.on_update(on_update)

    def _guarded(self, what: str, action: Callable[[], object], client: viser.ClientHandle | None) -> bool:
        try:
            action()
        except VppError as exc:
            self._notify(f"{what}: refused", str(exc), client)
            return False
        return True

    def _fault(self, message: str | None) -> None:
        if message is not None:
            self._notify("simulation reset", message, None)

    # ------------------------------------------------------------------ callbacks with side effects on widgets
    def _run_button(self, which: str) -> None:
        s = self.session
        if which == "Step":
            self._fault(s.step_once())
        elif which == "Reset":
            s.reset()
        else:
            self._toggle_play()

    def _toggle_play(self) -> None:
        s = self.session
        s.set_playing(not s.playing)
        self.show_playing(*s.playing_and_span())

    def show_playing(self, playing: bool, span: tuple[float, float] | None) -> None:
        """The run buttons and the timeline follow the session's playing state (a scenario pauses by itself);
        ``span``: the recording's (oldest, newest) t, which the timeline scrubs."""
        want = ("Pause" if playing else "Play", "Step", "Reset")
        paused_now = tuple(self.run.options) != want and not playing
        if tuple(self.run.options) != want:
            self.run.options = want
            self.timeline.disabled = playing or self.read_only
        if not playing and span is not None:
            # while paused the recording still grows (Step, a scenario's last frames): the timeline's range follows it,
            # and a timeline at its newest end stays there (one that was scrubbed back keeps its instant)
            top = max(span[1], span[0] + 0.01)
            if paused_now or (self.timeline.min, self.timeline.max) != (span[0], top):
                at_end = paused_now or float(self.timeline.value) >= float(self.timeline.max) - 1e-9
                with self.quiet():
                    self.timeline.min, self.timeline.max = span[0], top
                    if at_end:
                        self.timeline.value = span[1]

    def _run_scenario(self, client: viser.ClientHandle | None) -> None:
        chosen = str(self.scenario.value)
        if self._guarded("scenario", lambda: self.session.run_scenario(_choice(SCENARIO_LABELS, chosen, "scenario")), client):
            self.show_playing(*self.session.playing_and_span())

    def _set_controller(self, chosen: str) -> None:
        self.session.set_controller(_choice(CONTROLLERS, chosen, "controller"))

    def _set_compare(self) -> None:
        self.session.set_compare(_choice(COMPARE_WITH, str(self.compare_with.value), "compare with") if self.compare.value else None)

    def show_compare(self, compare: str | None) -> None:
        """The Compare checkbox and its dropdown follow the session (a comparison switched on or off by another
        tab of a shared session, or from code), without acting on it."""
        on = compare is not None
        with self.quiet():
            if bool(self.compare.value) != on:
                self.compare.value = on
            if compare is not None and self.compare_with.value != law_label(compare):
                self.compare_with.value = law_label(compare)

    def _set_robot(self, name: str) -> None:
        self.session.set_robot(name)
        with self.quiet():
            self.target.value = self.session.target

    # ------------------------------------------------------------------ per frame (called by the view)
    def show_status(self, snap: Snapshot) -> None:
        state = "playing" if snap.playing else "paused"
        vs = f" vs {law_label(snap.compare)}" if snap.compare else ""
        self.status.content = f"t = **{snap.t:.2f} s** · {state} · {snap.speed:g}× · {snap.label}{vs}"
        self.real_arm.show(snap)

    def show_caption(self, snap: Snapshot) -> None:
        text = "" if snap.caption is None else f"_{snap.caption}_" + (f"  \n{snap.result}" if snap.result else "")
        if self.caption.content != text:
            self.caption.content = text
