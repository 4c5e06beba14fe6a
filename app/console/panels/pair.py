"""The floating stereo pair: non-dominant (right) | dominant (left), as in the paper.

The console renders the pair once per frame into :class:`app.display.DisplayImages`; the
panel shows it as two ``<img>`` on the API's MJPEG streams of that rendering
(``?view=console``), and a click on the dominant image posts ``/api/attend-at``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

from app.display import DisplayImages
from app.render import draw_frame_code, render_view, to_jpeg

from ..views import api_base_js
from .base import Ui

__all__ = ["PANEL_WIDTH", "PAIR_SIZES", "FIT_PANEL_WIDTH", "PairPanel"]

PANEL_WIDTH = 320
"""Display width of each image of the pair at size "1x" (css px; 2x a 160x120 source)."""

FIT_PANEL_WIDTH = 760
"""Width (css px) of the pair's panel when "fit" is chosen; the user may resize it."""

PAIR_SIZES: dict[str, float | None] = {"1x": 1.0, "2x": 2.0, "fit": None}
"""Display sizes of the pair: multiples of :data:`PANEL_WIDTH` per image, or "fit" (both
images share the panel's width, whatever the panel is resized to: the way to a larger pair).
No "3x": its 1964-px panel covered the controls, tabs included, and the size is shared by
every browser, so a fresh one opened locked too (found by a new-user trial)."""


class PairPanel:
    """The pair's floating panel, and the rendering of each frame for it."""

    def __init__(self, ui: Ui, gui: Any) -> None:
        self.ui = ui
        self.size = "1x"
        self.panel = gui.add_panel()
        with self.panel.add_tab("Stereo pair", viser.Icon.CAMERA):
            self.dd_size = gui.add_dropdown(
                "pair size",
                tuple(PAIR_SIZES),
                initial_value=self.size,
                hint="1x, 2x: each image 320, 640 px wide; fit: the pair fills its panel",
            )
            self.dd_size.on_update(lambda _e: self._resize(self.dd_size.value))
            self.html_pair = gui.add_html(self.html())
        self._place()

    def _place(self) -> None:
        """Float the panel at a size holding the pair at :attr:`size`; "fit" starts at
        :data:`FIT_PANEL_WIDTH` (the canvas beside the controls at 1280 px), and the pair
        then follows the panel as it is resized."""
        k = PAIR_SIZES.get(self.size)
        w, h = self.ui.image_size
        if k is None:
            width = (FIT_PANEL_WIDTH - 52) / 2
            self.panel.float(x=8, y=8, width=FIT_PANEL_WIDTH, height=int(width * h / w) + 150)
            return
        width = k * PANEL_WIDTH
        self.panel.float(x=8, y=8, width=2 * width + 44, height=int(width * h / w) + 150)

    def _resize(self, size: str) -> None:
        if size not in PAIR_SIZES or size == self.size:
            return
        self.size = size
        self.html_pair.content = self.html()
        self._place()

    def render(
        self, snap: Any, layers: list[str], display: DisplayImages, frame_code: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """Draw ``snap``'s pair with ``layers`` and publish it; (dominant, non-dominant) RGB."""
        res = snap.result
        params = self.ui.session.params
        label = f"frame {res.frame}"
        h, w = snap.frame.dominant.shape
        if (w, h) != self.ui.image_size:
            self.ui.image_size = (w, h)
            self.html_pair.content = self.html()
        scale = 2 if w <= PANEL_WIDTH else 1
        views = []
        for camera, image in (
            ("nondominant", snap.frame.nondominant),
            ("dominant", snap.frame.dominant),
        ):
            rgb = render_view(
                image, res, params, camera=camera, layers=layers, scale=scale, label=label
            )
            if frame_code:
                draw_frame_code(rgb, res.frame)
            views.append(rgb)
        nd, dom = views
        display.publish(res.frame, to_jpeg(dom), to_jpeg(nd))
        return dom, nd

    def html(self) -> str:
        """The pair panel: two <img> on the API's MJPEG streams of the console's rendering;
        a click on the dominant one posts its source pixel to ``/api/attend-at``."""
        if self.ui.api_port is None:
            return "<p>No HTTP API runs with this console: the stereo pair is not shown.</p>"
        w, h = self.ui.image_size
        tok = self.ui.token_query()
        api = api_base_js(self.ui.api_port)
        k = PAIR_SIZES.get(self.size)
        shown = None if k is None else k * PANEL_WIDTH
        box = (w, h, False) if shown is None else (round(shown), round(shown * h / w), True)
        return (
            '<div id="otelo-pair" style="display:flex;gap:8px;width:100%">'
            + _img(api, tok, box, "nondominant", "non-dominant (right camera)")
            + _img(
                api,
                tok,
                box,
                "dominant",
                "dominant (left camera): click a target to attend",
                f' title="Click a target to attend to it" onclick="{_click_js(api, tok, w, h)}"',
                cursor="crosshair",
            )
            + '</div><div id="otelo-click" '
            'style="font-size:12px;min-height:1.3em;text-align:right"></div>'
        )


def _click_js(api: str, tok: str, w: int, h: int) -> str:
    """The dominant image's click handler: its source pixel to ``/api/attend-at``."""
    return (
        "var r=this.getBoundingClientRect();"
        f"var x=(event.clientX-r.left)*{w}/r.width-0.5,"
        f"y=(event.clientY-r.top)*{h}/r.height-0.5;"
        "var m=document.getElementById('otelo-click');"
        f"fetch({api}+'/api/attend-at?x='+x.toFixed(1)+'&y='+y.toFixed(1)+'{tok}',"
        "{method:'POST'}).then(function(q){return q.json().then(function(j){"
        "say(q.ok?'Attending to target '+j.target_id:"
        "(j.detail&&j.detail[0]?j.detail[0].message:'refused'));});})"
        ".catch(function(e){say('API unreachable: '+e);});"
        # the answer to this click, for CLICK_NOTE_S: what is attended later (a release,
        # the dropdown) the banner and the status line tell
        "function say(t){m.textContent=t;clearTimeout(m._t);"
        f"m._t=setTimeout(function(){{m.textContent='';}},{int(CLICK_NOTE_S * 1000)});}}"
    )


CLICK_NOTE_S = 5.0
"""Seconds the answer to a click on the dominant image stays under it (a new-user trial found
'Attending to target 410' still shown after Release and after attending another target)."""


def _img(
    api: str,
    tok: str,
    box: tuple[int, int, bool],
    camera: str,
    caption: str,
    extra: str = "",
    cursor: str = "default",
) -> str:
    """One camera's ``<img>`` on its stream of the console's view, ``box`` = (width, height,
    True) in css px, or (source width, source height, False): half the pair's width, the
    source's aspect ("fit")."""
    # innerHTML runs no <script>: the stream's address is set by the handler of the
    # placeholder's load error, from the page's own location
    path = f"/api/stream/{camera}.mjpg?view=console{tok}"
    load = f"this.onerror=null;this.src={api}+'{path}'"
    w, h, fixed = box
    if fixed:
        size, fig = f'width="{w}" height="{h}" style="', 'style="margin:0"'
    else:
        size = f'style="width:100%;height:auto;aspect-ratio:{w}/{h};'
        fig = 'style="margin:0;flex:1 1 0;min-width:0"'
    return (
        f'<figure {fig}><img id="otelo-{camera}" crossorigin="anonymous" '
        f'src="data:," onerror="{load}" alt="{caption}" '
        f'{size}display:block;background:#000;image-rendering:pixelated;cursor:{cursor}"{extra}>'
        f'<figcaption style="font-size:12px">{caption}</figcaption></figure>'
    )
