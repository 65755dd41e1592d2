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


PROJECTOR = 1.5
"""The projector option's scale of the page's text (the panel, the plots' text and fonts, the scene's labels): the
panel's smallest text, viser's compact buttons at 11.1 px, becomes 16.6 px."""
PROJECTOR_MIN_PX = 16
"""The projector option's smallest text [px] (a projected page read from the back row)."""
PROJECTOR_LABEL = "Projector (large text)"
"""The projector checkbox's label: viewer.a11y remembers its state in the tab (and reads ``?projector=1``)."""


def projector_css(scale: float) -> str:
    """The rules of the projector option: the root font size (viser's and Mantine's sizes are in rem and em), the
    uPlot legends and titles, which are in px, and a floor for every other text."""
    if scale == 1.0:
        return ""
    return (
        f"html {{ font-size: {16 * scale:g}px !important; }}\n"
        f".uplot .u-title {{ font-size: {14 * scale:g}px !important; }} .uplot .u-legend {{ font-size: {12 * scale:g}px !important; }}\n"
        # what viser or Mantine sizes in px or small em (the sliders' marks, 9.6 px): never below PROJECTOR_MIN_PX
        f"#root :is(p, span, label, div, button, input, td, th, li, a, strong, em) "
        f"{{ font-size: max({PROJECTOR_MIN_PX}px, 1em) !important; }}\n"
    )


def style_html(title: str = "", first: str = "", scale: float = 1.0) -> str:
    """The ``<style>`` element for ``gui.add_html``, with the accessibility script (viewer.a11y; ``title``: the panel's
    title, marked as the page's heading; ``first``: the label of the widget row the first Tab goes to; ``scale``: the
    projector option's text scale, 1 without it)."""
    return f"<style>{PAGE_CSS}{projector_css(scale)}</style>" + a11y_html(title, first, PROJECTOR_LABEL)


def configure(gui: object, **options: object) -> None:
    """viser's theme with THEME (and ``options``: viser's other ``configure_theme`` arguments)."""
    gui.configure_theme(**{**THEME, **options})  # type: ignore[attr-defined]
