"""The pages' own style sheet: a ``<style>`` element the demonstrator's control panel and every lesson page carry
(viser's public ``gui.add_html``).

viser renders a GUI html element as given, and a ``<style>`` element applies to the whole page, so the rules
below reach viser's own layout without any private API. They are plain CSS over viser's Mantine classes:

- contrast (WCAG AA, 4.5:1): the labels' dimmed grey darker, outline buttons in the brand colour itself (viser's
  theme gives them a lighter shade of it);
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

from viewer.a11y import a11y_html

TOUCH_PX = 40
"""Smallest height of a touch target on a phone [px]."""
PHONE_MAX_PX = 575
"""Widest viewport viser lays out as a phone (its Mantine breakpoint xs is 36em = 576 px)."""
SHEET_MAX = "52%"
"""Height the phone's bottom sheet may take (viser: 60 %): the arm keeps the upper part of the screen."""

BRAND_RGB = (24, 92, 184)
"""viser's primary colour for the page (``configure_theme(brand_color=...)``): white on it and it on white both
above 4.5:1 (WCAG AA), where Mantine's default blue #228be6 gives 3.55:1."""
BRAND_HEX = "#{:02x}{:02x}{:02x}".format(*BRAND_RGB)
"""The same colour, for the style sheet: viser's theme derives its shades from BRAND_RGB and uses a lighter one
for outline and filled buttons (#2b7ae3: 4.2:1), so the style sheet sets the brand colour itself for both."""
DIMMED = "#5c636b"
"""The labels' "dimmed" grey (Mantine's #868e96 is 3.3:1 on white; this is 6:1)."""
THEME = {"show_logo": False, "show_share_button": False, "brand_color": BRAND_RGB}
"""What the page asks of viser's theme: no logo (an image without a text alternative), no share button, the brand colour."""

PAGE_CSS = f"""
:root, [data-mantine-color-scheme] {{
  --mantine-color-dimmed: {DIMMED} !important;
  --mantine-color-custom-outline: {BRAND_HEX} !important; --mantine-color-custom-filled: {BRAND_HEX} !important;
  --mantine-primary-color-filled: {BRAND_HEX} !important;
}}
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


def style_html(title: str = "", first: str = "") -> str:
    """The ``<style>`` element for ``gui.add_html``, with the accessibility script (viewer.a11y; ``title``: the panel's
    title, marked as the page's heading; ``first``: the label of the widget row the first Tab goes to)."""
    return f"<style>{PAGE_CSS}</style>" + a11y_html(title, first)


def configure(gui: object, **options: object) -> None:
    """viser's theme with THEME (and ``options``: viser's other ``configure_theme`` arguments)."""
    gui.configure_theme(**{**THEME, **options})  # type: ignore[attr-defined]
