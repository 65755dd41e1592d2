"""The pages' own style sheet: a ``<style>`` element the demonstrator's control panel and every lesson page carry
(viser's public ``gui.add_html``).

viser renders a GUI html element as given, and a ``<style>`` element applies to the whole page, so the rules
below reach viser's own layout without any private API. They are plain CSS over viser's Mantine classes:

- the Push and run button groups keep one row in the 330 px panel (less padding per button);
- the number box of a disabled slider (a watcher's) takes no clicks: viser disables the slider, not its box;
- on a phone (below viser's mobile breakpoint, 576 px wide): the bottom sheet spans the screen's width (viser
  makes it 20em wide, inline) and its height leaves the upper part of the screen to the arm; every button,
  tab, input and checkbox is at least TOUCH_PX tall.

A rule that no longer matches viser's markup (a new viser version) costs only the look it gave: nothing depends
on it. tests/test_app_page.py measures what the rules are for (one row of Push buttons, touch targets, the sheet's
width) in Chromium.
"""

from __future__ import annotations

TOUCH_PX = 40
"""Smallest height of a touch target on a phone [px]."""
PHONE_MAX_PX = 575
"""Widest viewport viser lays out as a phone (its Mantine breakpoint xs is 36em = 576 px)."""
SHEET_MAX = "52%"
"""Height the phone's bottom sheet may take (viser: 60 %): the arm keeps the upper part of the screen."""

PAGE_CSS = f"""
button[data-size="compact-xs"] {{ --button-padding-x: 0.3rem !important; }}
.mantine-Slider-root[data-disabled] + .mantine-NumberInput-root {{ pointer-events: none; opacity: 0.6; }}
@media (max-width: {PHONE_MAX_PX}px) {{
  div[style*="max-height: 60%"] {{ width: 100vw !important; max-height: {SHEET_MAX} !important; }}
  div[style*="max-height: 60%"] div[style*="width: 20em"] {{ width: 100vw !important; }}
  .mantine-Button-root {{ min-height: {TOUCH_PX}px; --button-height: {TOUCH_PX}px !important; }}
  .mantine-Tabs-tab {{ min-height: {TOUCH_PX}px; }}
  .mantine-Input-input, .mantine-Select-input, .mantine-NumberInput-input {{ min-height: {TOUCH_PX}px !important; }}
  .mantine-Checkbox-body {{ min-height: {TOUCH_PX}px; align-items: center; }}
  .mantine-Slider-root {{ min-height: {TOUCH_PX}px; }}
}}
"""


def style_html() -> str:
    """The ``<style>`` element for ``gui.add_html``."""
    return f"<style>{PAGE_CSS}</style>"
