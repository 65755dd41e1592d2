"""What a widget means to the guard (app.serve.guard), said where the widget is made (app.page.panel).

A widget is marked when it is created (:func:`mark`); the guard asks :func:`role_of` for the handle a message
is about, never its display label (a label is text for people: renaming one must not change what the guard
does):

- ``Role.COSTLY``: its change rebuilds a scene or restarts a run (a new robot, a comparison, a scenario, a
  replay, a new task); the guard takes at most one such change a second from a tab;
- ``Role.WATCHER``: a read-only tab (a watcher of a shared demonstrator) may still use it (its own download,
  its own lesson link); a watcher's panel shows it enabled.

The marks are held by the handle's identity and dropped when the handle is collected.
"""

from __future__ import annotations

import enum
import threading
import weakref
from typing import TypeVar


class Role(enum.Flag):
    NONE = 0
    COSTLY = enum.auto()
    """Its change rebuilds a scene or restarts a run: rate-limited per tab."""
    WATCHER = enum.auto()
    """A watcher (read-only tab) may still use it."""


_roles: dict[int, Role] = {}  # id(handle) -> its role, while the handle lives
_lock = threading.Lock()
H = TypeVar("H")


def _forget(key: int) -> None:
    with _lock:
        _roles.pop(key, None)


def mark(handle: H, role: Role) -> H:
    """``handle``, marked with ``role`` (added to any role it has)."""
    key = id(handle)
    with _lock:
        known = key in _roles
        _roles[key] = _roles.get(key, Role.NONE) | role
    if not known:
        weakref.finalize(handle, _forget, key)
    return handle


def role_of(handle: object) -> Role:
    """The role ``handle`` was marked with (Role.NONE for an unmarked widget, e.g. a lesson page's)."""
    return _roles.get(id(handle), Role.NONE)
