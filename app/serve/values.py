"""What a value or a message a tab sends may be (app.serve.guard asks): its shape, its widget's type and bounds, its step.

- :func:`malformed`: a decoded message's fields have the shapes viser's types give them (a uuid is a string, a
  position three finite numbers...);
- :func:`check_value`: a widget update's value is of the widget's own type, in its bounds, one of its options;
- :func:`snapped`: a number on its widget's step grid (what a value costs to derive is then remembered by the
  values a slider can show).
"""

from __future__ import annotations

import dataclasses
import decimal
import math
import typing
from typing import Any, TypeGuard

from viewer import viser_private as vp

MAX_TEXT = 1000
"""Longest string a tab may send as a value [characters]."""
SHORT = 60
"""Characters of a refused value quoted in a log line or a notification."""


def short(value: object) -> str:
    """A bounded description of a value (type and the start of its repr)."""
    text = repr(value) if not isinstance(value, (str, bytes)) or len(value) < SHORT else repr(value[:SHORT]) + "..."
    return f"{type(value).__name__} {text[: SHORT + 10]}"


def _number(x: object) -> TypeGuard[float]:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def snapped(handle: vp.InputHandle, value: object) -> object:
    """``value`` (already checked) on its widget's step grid: min + n step, rounded to the step's decimals, within
    [min, max] (a number, or each number of a tuple); unchanged for a widget without a numeric step."""
    props = vp.widget_state(handle).props
    step_: object = getattr(props, "step", None)
    lo_: object = getattr(props, "min", None)
    hi_: object = getattr(props, "max", None)
    if not _number(step_) or not step_ > 0.0:
        return value
    step = float(step_)
    origin = float(lo_) if _number(lo_) else 0.0
    lo = float(lo_) if _number(lo_) else -math.inf
    hi = float(hi_) if _number(hi_) else math.inf
    exponent = decimal.Decimal(repr(step)).normalize().as_tuple().exponent
    places = max(0, -exponent) if isinstance(exponent, int) else 12

    def snap(v: float) -> float:
        steps = (v - origin) / step
        if not math.isfinite(steps):  # 1e308 in steps of 0.1: left as sent, for the widget's own check to refuse
            return v
        out = min(max(round(origin + round(steps) * step, places), lo), hi)
        return int(out) if isinstance(v, int) and float(out).is_integer() else out

    if _number(value):
        return snap(value)
    if isinstance(value, (list, tuple)) and all(_number(v) for v in value):
        return tuple(snap(v) for v in value)
    return value


_SHAPES: dict[type, dict[str, Any]] = {}


def malformed(message: Any) -> str | None:  # a decoded dataclass of viser._messages
    """Why a decoded message's fields do not have the shapes its type declares (None: they do): strings where viser
    says str, finite numbers where it says float or int, tuples of the declared length (a uuid that is a list, a
    camera of 5,000 coordinates...)."""
    cls = type(message)
    hints = _SHAPES.get(cls)
    if hints is None:
        hints = _SHAPES[cls] = typing.get_type_hints(cls)
    for f in dataclasses.fields(message):
        why = _shape(getattr(message, f.name), hints.get(f.name, Any))
        if why is not None:
            return f"{cls.__name__}.{f.name}: {why}"
    return None


def _shape(value: Any, hint: Any, depth: int = 0) -> str | None:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union:
        if value is None and type(None) in args:
            return None
        whys = [_shape(value, a, depth) for a in args if a is not type(None)]
        return None if any(w is None for w in whys) else (whys[0] if whys else "not None")
    if hint is str:
        ok = isinstance(value, str) and len(value) <= MAX_TEXT
        return None if ok else f"a string of at most {MAX_TEXT} characters, got {short(value)}"
    if hint in (float, int):
        return None if _number(value) and math.isfinite(value) else f"a finite number, got {short(value)}"
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            return f"a tuple, got {short(value)}"
        if len(args) == 2 and args[1] is Ellipsis:
            if len(value) > 64 or depth > 2:
                return f"at most 64 values, got {len(value)}"
            items = list(zip(value, [args[0]] * len(value), strict=True))
        else:
            if len(value) != len(args):
                return f"{len(args)} values, got {len(value)}"
            items = list(zip(value, args, strict=True))
        for v, a in items:
            why = _shape(v, a, depth + 1)
            if why is not None:
                return why
        return None
    return None  # Any, dicts (a GUI update's values are checked against its widget), literals, bytes


def check_value(handle: vp.InputHandle, value: object) -> str | None:
    """Why a tab may not set ``handle`` to ``value`` (None: it may)."""
    impl = vp.widget_state(handle)
    props = impl.props
    label = getattr(props, "label", "widget")
    if impl.removed or not getattr(props, "visible", True):
        return f"{label} is not on the page"
    if getattr(props, "disabled", False):
        return f"{label} is disabled"
    current = impl.value
    if impl.is_button:  # a button (True), or one of a button group's options
        options = getattr(props, "options", None)
        if options is not None:
            return None if isinstance(value, str) and value in options else f"{label} has no button {short(value)}"
        return None if value is True else f"a click is True, got {short(value)}"
    if isinstance(current, bool):
        return None if isinstance(value, bool) else f"{label} takes true or false, got {short(value)}"
    if _number(current):
        if not _number(value):
            return f"{label} takes a number, got {short(value)}"
        if not math.isfinite(value):
            return f"{label} must be a finite number, got {value}"
        lo, hi = getattr(props, "min", None), getattr(props, "max", None)
        if _number(lo) and _number(hi) and not lo <= value <= hi:
            return f"{label} must be between {lo:g} and {hi:g}, got {value:g}"
        return None
    if isinstance(current, str):
        if not isinstance(value, str) or len(value) > MAX_TEXT:
            return f"{label} takes a string of at most {MAX_TEXT} characters, got {short(value)}"
        options = getattr(props, "options", None)
        if options is not None and value not in options:
            return f"{label} has no option {short(value)}"
        return None
    if isinstance(current, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(current):
            return f"{label} takes {len(current)} values, got {short(value)}"
        if not all(_number(v) and math.isfinite(v) for v in value):
            return f"{label} takes {len(current)} finite numbers, got {short(value)}"
        return None
    return f"{label} takes no value from a tab"
