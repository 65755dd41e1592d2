"""The drawing's hooks into private APIs of viser and Pinocchio: every reach of viewer/ (and of the pages) under them.

Why this module exists: drawing an arm for every tab of a class, 30 times a second, costs more than the public APIs
of viser 1.1 and Pinocchio 4.1 allow in a few places, and the shared panels must read a GUI's widgets, which viser
does not list. These reaches live here, and only here and in app/serve/viser_hooks.py (the server's hooks);
tests/test_layers.py fails on a private name of a dependency anywhere else. The versions are
pinned in pyproject.toml (viser 1.1.x, Pinocchio 4.1.x; the comment beside the pins names this module): a new minor
version is checked here and in app/serve/viser_hooks.py first. Each hook below is a paragraph that can go to the
dependency's issue tracker as it stands: what it does today, the public API that would replace the hook, and why the
project needs it.

viser 1.1
---------
**Float32 plot data** (:func:`send_plot_data`). Today ``GuiUplotHandle.data``'s setter casts every array to float64
before sending, although the client builds typed arrays of any dtype: twice the bytes on the wire. Proposed: a
``data`` setter that keeps the arrays' dtype (float32 and float64 at least; or an explicit ``dtype=`` of
``add_uplot``). The project needs it because every tab's time plots are updated 10 times a second (app.page.view.PLOT_EVERY
ticks of 30 Hz), up to POINTS (app.page.plots) points per series each time.

**A pose without the comparison** (:func:`send_position`, :func:`send_wxyz`). Today a scene node's ``position`` and
``wxyz`` setters run ``np.allclose`` against the old value before queueing the message; at 30 poses a tick that
costs more than the message. Proposed: setters that compare cheaply (a tuple equality) or a batch pose update
(``SceneApi.set_poses(names, positions, wxyzs)``). The project needs it because every tab draws its own arm, and
the caller knows already which links moved.

**Listing a GUI's widgets** (:func:`gui_input_handles`, :func:`gui_input_handle`, :func:`widget_state`). Today a
``GuiApi`` keeps its input handles in a private mapping by uuid, and a handle's props (label, bounds, options,
whether it was removed, whether it is a button) sit on its private state. Proposed: ``GuiApi.input_handles()`` (an
iterator, or a lookup by uuid) and read-only ``handle.props`` / ``handle.removed``. The project needs it because a
watcher's panel of a shared demonstrator follows the teacher's widget by widget, and the guard checks an incoming
value against the widget it is for.

**Asking a tab for its camera** (:func:`ask_camera`). Today a tab reports its camera when it moves and, through a
ResizeObserver, when its canvas is resized; but that observer reads the canvas's drawing-buffer size before
react-three-fiber has resized it, so the report after a resize (a panel made wider, a window resized, a phone
turned) carries the old size, and no report follows. ``CameraHandle.fov``'s setter sends nothing for an unchanged
field of view. Proposed: the client's report read after the drawing buffer's resize (or the canvas's CSS size in
the message), or a ``CameraHandle.request_update()``. The project needs it because the scene's label is laid out
inside the canvas from the tab's reported camera (viewer.label_layout); the hook queues viser's own
``SetCameraFovMessage`` with the unchanged field of view, after which the client reports its camera.

(Not a hook, a note for the same tracker: ``_GuiInputHandle.value``'s setter is defined two methods below its getter,
so mypy takes ``value`` for read-only and refuses ``handle.value = v`` on every typed handle. The app leaves the
widgets it assigns untyped (the panel's GUI, the shared panels' inputs) until the setter follows its getter.)

Pinocchio 4.1
-------------
**A mesh cache** (:class:`MeshFilesOnce`). Today ``ViserVisualizer._add_mesh_from_path`` reads and converts a mesh
file for every arm it draws (a UR5 costs 0.46 s per tab). Proposed: a mesh cache in ``ViserVisualizer`` (or a public,
overridable loader ``add_mesh_from_path``). The project needs it because each tab loads its own arm; the mixin
routes the loader to the subclass's ``add_mesh_file``, which reads each file once per process.
"""

from __future__ import annotations

from typing import Any, cast

import viser
from viser import _messages

InputHandle = viser.GuiInputHandle[Any]
"""A widget that takes input, as the handles below give it: a slider, a dropdown... or a button (viser's buttons are
of a private base class of GuiInputHandle, without ``on_update``; their ``value`` is the click)."""


# ---------------------------------------------------------------------- a GUI's widgets
def gui_input_handle(gui: viser.GuiApi, uuid: str) -> InputHandle | None:
    """The widget handle of ``uuid`` in a GUI API (a client's or the server's), None if it has none."""
    return cast("InputHandle | None", gui._gui_input_handle_from_uuid.get(uuid))


def gui_input_handles(gui: viser.GuiApi) -> list[InputHandle]:
    """Every input widget handle of a GUI API (a client's or the server's), buttons included."""
    return cast("list[InputHandle]", list(gui._gui_input_handle_from_uuid.values()))


def widget_state(handle: InputHandle) -> Any:
    """A widget's internal state: ``.props`` (label, min, max, options, visible, disabled), ``.value``, ``.removed``,
    ``.is_button``."""
    return handle._impl


# ---------------------------------------------------------------------- fast scene and plot updates
def send_position(handle: viser.SceneNodeHandle, position: list[float]) -> None:
    """Set a scene node's position, the caller having checked that it moved (what the setter does after its check)."""
    impl = handle._impl
    impl.position[:] = position
    impl.api._queue_scene_message(_messages.SetPositionMessage(impl.name, (position[0], position[1], position[2])))


def send_wxyz(handle: viser.SceneNodeHandle, wxyz: list[float]) -> None:
    """As :func:`send_position`, for the orientation (a unit quaternion w, x, y, z)."""
    impl = handle._impl
    impl.wxyz[:] = wxyz
    impl.api._queue_scene_message(_messages.SetOrientationMessage(impl.name, (wxyz[0], wxyz[1], wxyz[2], wxyz[3])))


def send_plot_data(handle: viser.GuiUplotHandle, data: tuple[Any, ...]) -> None:
    """Replace a uPlot's data with arrays of any dtype (float32 here), keeping the handle's own copy in step."""
    props: Any = handle._impl.props  # GuiUplotProps, typed by viser as the protocol of every widget's props
    props.data = data
    handle._queue_update("data", data)


def ask_camera(client: viser.ClientHandle) -> None:
    """Make a tab report its camera (and canvas size) again: viser's client answers a field-of-view message so."""
    client._websock_connection.queue_message(_messages.SetCameraFovMessage(float(client.camera.fov)))


# ---------------------------------------------------------------------- Pinocchio's viser visualiser
class MeshFilesOnce:
    """Mixin for a ``pinocchio.visualize.ViserVisualizer`` subclass: its mesh files go through the subclass's
    ``add_mesh_file(name, mesh_path, color, scale)`` (Pinocchio's private ``_add_mesh_from_path``)."""

    def add_mesh_file(self, name: str, mesh_path: str, color: Any, scale: Any) -> Any:
        raise NotImplementedError

    def _add_mesh_from_path(self, name: str, mesh_path: str, color: Any, scale: Any) -> Any:
        return self.add_mesh_file(name, mesh_path, color, scale)
