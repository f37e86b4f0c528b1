r"""Figures that move: matplotlib's JavaScript player, made fit for the book's pages.

Each function here takes data a chapter has computed (a trajectory, a table history, a
parameter grid) and returns a :class:`Player`: a matplotlib figure together with the
function that draws its frame :math:`k`, for :math:`k = 0, \dots, n - 1`. A notebook shows
a player by ending a cell with it. Its HTML is matplotlib's own player
(``matplotlib.animation.HTMLWriter``, as ``Animation.to_jshtml`` writes it: the frames as
PNG images and a small script), which runs in a static page opened from disk, with no
kernel and no network. Each frame is grabbed as the figure's pixels and stored once, as a
palette PNG. The HTML is then adjusted for the book:

* the element ids are fixed (the player's ``name``) instead of random, so a notebook
  re-executes to the same output;
* nothing plays by itself, and a run plays once (no loop) unless the reader chooses
  otherwise; for a reader who asks the system for reduced motion (``prefers-reduced-motion``)
  the repeating modes are switched off;
* the buttons draw their icons inline (matplotlib's player loads an icon font from a CDN),
  every control has an accessible name, and the frame image has an ``alt`` text and an
  initial ``src`` (frame 0), so the first frame shows even where scripts do not run;
* the player shrinks to the width of its column (no sideways scrolling on a phone);
* in print the controls are left out and a chosen still frame stands in for the player,
  with a caption that says what moves in the online book.

The frames' data, not their pixels, is what a test checks: every player keeps in
``Player.artists`` the matplotlib artists that change from frame to frame, so that after
``player.draw(k)`` a test can read what frame :math:`k` shows.
"""

from __future__ import annotations

import base64
import html as html_lib
import io
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import as_float_array, check_integer, check_positive
from .plotting import PALETTE

__all__ = [
    "PNG_COLOURS",
    "Player",
    "frame_data",
    "decode_frame",
    "plain_text",
    "rod_ends",
    "pendulum_player",
    "backward_recursion_player",
    "gridworld_episodes_player",
    "policy_slider_player",
    "estimator_law_player",
    "reinforce_grid_player",
]

PNG_COLOURS = 256
"""Colours of each frame's palette (the frames are palette PNGs)."""

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,39}$")
_UUID = re.compile(r"_anim_img([0-9a-f]{32})\b")
_FRAME = re.compile(r'frames\[(\d+)\] = "data:image/png;base64,((?:[A-Za-z0-9+/=]|\\\n)+)"')

# Icons for matplotlib's buttons (its player takes them from an icon font on a CDN, which a
# reader offline never gets). 16 x 16 paths, in the order of the buttons.
_ICONS = {
    "fa fa-minus": "M2 7h12v2H2z",
    "fa fa-fast-backward": "M2 2h2v12H2zM15 2v12L9 8zM9 2v12L3 8z",
    "fa fa-step-backward": "M3 2h2v12H3zM14 2v12L6 8z",
    "fa fa-play fa-flip-horizontal": "M13 2v12L3 8z",
    "fa fa-pause": "M3 2h4v12H3zM9 2h4v12H9z",
    "fa fa-play": "M3 2v12l10-6z",
    "fa fa-step-forward": "M11 2h2v12h-2zM2 2v12l8-6z",
    "fa fa-fast-forward": "M12 2h2v12h-2zM1 2v12l6-6zM7 2v12l6-6z",
    "fa fa-plus": "M7 2h2v5h5v2H9v5H7V9H2V7h5z",
}

_STYLE = """<style>
.book-player {{ margin: 1rem 0; max-width: 100%; }}
.book-player .animation {{ display: block; max-width: 100%; text-align: center; }}
.book-player .animation img {{ display: block; max-width: 100%; height: auto; margin: 0 auto; }}
.book-player input[type=range].anim-slider {{ display: block; width: 100%; max-width: 32rem; margin: 0.5rem auto 0; }}
.book-player .anim-buttons {{ display: flex; flex-wrap: wrap; justify-content: center; gap: 0.25rem; }}
.book-player .anim-buttons button {{ width: 2.5rem; height: 2.25rem; padding: 0; display: inline-flex;
  align-items: center; justify-content: center; }}
.book-player .anim-buttons svg {{ width: 1rem; height: 1rem; fill: currentColor; }}
.book-player .anim-state {{ display: flex; flex-wrap: wrap; justify-content: center; align-items: center;
  gap: 0.25rem 0.75rem; }}
.book-player figcaption {{ margin-top: 0.5rem; }}
.book-player .book-player-still, .book-player .book-player-print {{ display: none; }}
@media print {{
  .book-player .animation, .book-player .book-player-screen {{ display: none !important; }}
  .book-player .book-player-still {{ display: block; max-width: 100%; height: auto; margin: 0 auto; }}
  .book-player .book-player-print {{ display: inline; }}
}}
</style>
"""

# For a reader who prefers reduced motion: no repeating mode (the player never plays by itself
# in any case); once is the default for everyone.
_REDUCED_MOTION = """<script>
(function () {{
  var query = window.matchMedia && window.matchMedia("(prefers-reduced-motion: reduce)");
  if (!query || !query.matches) return;
  var form = document.forms["_anim_loop_select{id}"];
  if (!form) return;
  Array.prototype.forEach.call(form.elements, function (input) {{
    input.checked = input.value === "once";
    input.disabled = input.value !== "once";
  }});
  document.getElementById("player-{name}").setAttribute("data-reduced-motion", "true");
}})();
</script>
"""


class Player:
    r"""A figure whose frames a reader steps through, shown as matplotlib's JavaScript player.

    Parameters
    ----------
    name : str
        Lower-case letters, digits and ``_``, starting with a letter (at most 40): the fixed
        element id of the player (``player-<name>``); unique on its page.
    figure : matplotlib.figure.Figure
        The figure; its layout is fixed after frame 0 is drawn, so that frames line up.
    draw : callable
        ``draw(k)`` updates the figure's artists to frame ``k``.
    n_frames : int
        Number of frames, >= 1.
    artists : dict
        The artists that change from frame to frame, by name, for tests and for readers who
        want to look at a frame's data. The frames are drawn in layers from them (what comes
        before them in matplotlib's order is drawn once); a frame in which anything else changed
        is drawn whole, so a missing entry costs time, never a wrong frame.
    alt : str
        Text alternative of the frame image (what frame 0 shows).
    caption : str
        What the figure shows and what moves; printed under the player.
    interval : int
        Milliseconds per frame when playing.
    still : int
        The frame printed in place of the player (0 by default).
    dpi : float
        Resolution of the frames (the figure's size in inches times ``dpi`` is their size in pixels).

    Attributes
    ----------
    frame_labels : list of str
        A short description of each frame (e.g. ``"t = 0.40 s"``), used in the caption and by tests.
    """

    def __init__(
        self,
        name: str,
        figure: Any,
        draw: Any,
        n_frames: int,
        artists: dict[str, Any],
        *,
        alt: str,
        caption: str,
        frame_labels: list[str],
        interval: int = 200,
        still: int = 0,
        dpi: float = 90.0,
    ):
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(
                "name must be 1 to 40 lower-case letters, digits or '_', starting with a letter; "
                f"got {name!r}"
            )
        self.name = name
        self.n_frames = check_integer(n_frames, "n_frames", minimum=1)
        self.still = check_integer(still, "still")
        if self.still >= self.n_frames:
            raise ValueError(f"still must be a frame index in 0 … {self.n_frames - 1}, got {still}")
        self.interval = check_integer(interval, "interval", minimum=1)
        self.dpi = check_positive(dpi, "dpi")
        for label, text in (("alt", alt), ("caption", caption)):
            if not isinstance(text, str) or not text.strip():
                raise ValueError(f"{label} must be a non-empty description of the figure, got {text!r}")
        if len(frame_labels) != self.n_frames:
            raise ValueError(f"frame_labels must have one label per frame ({self.n_frames}), got {len(frame_labels)}")
        self.alt, self.caption, self.frame_labels = alt.strip(), caption.strip(), list(frame_labels)
        self.figure, self.artists, self._draw = figure, artists, draw
        self._html: str | None = None
        self.draw(0)
        for _ in range(3):  # constrained layout settles in two or three passes
            figure.draw_without_rendering()
        figure.set_layout_engine("none")

    def draw(self, k: int) -> None:
        """Update the figure to frame ``k`` (0 <= k < ``n_frames``)."""
        k = check_integer(k, "k")
        if k >= self.n_frames:
            raise ValueError(f"k must be a frame index in 0 … {self.n_frames - 1}, got {k}")
        self._draw(k)

    def to_html(self) -> str:
        """The player as a self-contained HTML fragment (computed once, then cached)."""
        if self._html is None:
            self._html = self._build_html()
        return self._html

    def _repr_html_(self) -> str:
        return self.to_html()

    def __repr__(self) -> str:
        return f"<Player {self.name!r}: {self.n_frames} frames>"

    def _build_html(self) -> str:
        import matplotlib as mpl
        from matplotlib.animation import FuncAnimation

        animation = FuncAnimation(
            self.figure, self.draw, frames=range(self.n_frames), interval=self.interval, repeat=False
        )
        settings = {"savefig.dpi": self.dpi, "animation.frame_format": "png", "savefig.bbox": "standard"}
        with mpl.rc_context(settings), tempfile.TemporaryDirectory() as folder:
            path = Path(folder, "player.html")
            animation.save(str(path), writer=_palette_writer(1000 / self.interval, self.artists))
            raw = path.read_text(encoding="utf8")
        return self._adapt(raw)

    def _adapt(self, raw: str) -> str:
        ids = set(_UUID.findall(raw))
        if len(ids) != 1:
            raise RuntimeError(f"expected one player id in matplotlib's HTML, found {len(ids)}")
        page_id = "_" + self.name
        out = raw.replace(ids.pop(), page_id)
        out = re.sub(r'<link rel="stylesheet"\s+href="https://[^"]*font-awesome[^"]*">\s*', "", out)
        for icon, path in _ICONS.items():
            svg = (f'<svg viewBox="0 0 16 16" aria-hidden="true" focusable="false">'
                   f'<path d="{path}"/></svg>')
            out = out.replace(f'<i class="{icon}"></i>', svg)
        if "fa fa-" in out or "https://" in out:
            raise RuntimeError("matplotlib's player refers to an icon or a resource this module does not replace")
        frames = frame_data(out)
        if len(frames) != self.n_frames:
            raise RuntimeError(f"matplotlib's player holds {len(frames)} frames, expected {self.n_frames}")
        alt = html_lib.escape(self.alt, quote=True)
        width, height = (round(v * self.dpi) for v in self.figure.get_size_inches())
        out = out.replace(
            f'<img id="_anim_img{page_id}">',
            f'<img id="_anim_img{page_id}" alt="{alt}" width="{width}" height="{height}" '
            f'src="data:image/png;base64,{frames[0]}">',
        )
        out, forms = re.subn(
            r'<form title="Repetition mode" aria-label="Repetition mode" action="#n" '
            r'name="([^"]+)"\s+class="anim-state">',
            r'<form action="#n" name="\1" class="anim-state">'
            r'<div class="anim-state" role="radiogroup" aria-label="Repetition mode">',
            out,
        )
        if forms != 1 or out.count("</form>") != 1:
            raise RuntimeError("matplotlib's player does not hold the one repetition-mode form this module expects")
        out = out.replace("</form>", "</div></form>")
        out = out.replace(
            f'<input id="_anim_slider{page_id}" type="range"',
            f'<input id="_anim_slider{page_id}" type="range" aria-label="Frame (1 to {self.n_frames})"',
        )
        still_alt = html_lib.escape(f"{self.alt} (frame {self.still + 1} of {self.n_frames})", quote=True)
        caption = html_lib.escape(self.caption)
        screen = (f"Press play, step with the arrow buttons or drag the slider: {self.n_frames} frames, "
                  f"from {self.frame_labels[0]} to {self.frame_labels[-1]}.")
        printed = (f"Shown: frame {self.still + 1} of {self.n_frames} ({self.frame_labels[self.still]}); "
                   f"the online book plays all {self.n_frames} frames.")
        return (
            f'<figure class="book-player" id="player-{self.name}" data-frames="{self.n_frames}">\n'
            + _STYLE.format()
            + out.strip()
            + f'\n<img class="book-player-still" alt="{still_alt}" width="{width}" height="{height}" '
            f'src="data:image/png;base64,{frames[self.still]}">\n'
            f"<figcaption>{caption} <span class=\"book-player-screen\">{html_lib.escape(screen)}</span>"
            f'<span class="book-player-print">{html_lib.escape(printed)}</span></figcaption>\n'
            + _REDUCED_MOTION.format(id=page_id, name=self.name)
            + "</figure>\n"
        )


def frame_data(html: str) -> list[str]:
    """The base64 PNG data of every frame of a player's HTML, in frame order (without line breaks)."""
    found = {int(k): data.replace("\\\n", "") for k, data in _FRAME.findall(html)}
    if sorted(found) != list(range(len(found))):
        raise ValueError("the player's frames are not numbered 0, 1, 2, ...")
    return [found[k] for k in range(len(found))]


def decode_frame(data: str) -> bytes:
    """The PNG bytes of one frame from :func:`frame_data`."""
    return base64.b64decode(data)


def _palette_png(rgba: bytes, size: tuple[int, int], colours: int = PNG_COLOURS) -> str:
    """A frame, the RGBA pixels of the figure (``size`` = (width, height)), as a base64 palette PNG.

    The pixels are quantized to ``colours`` colours without dithering. A figure of lines and flat
    colours holds fewer than 256 colours that matter; the palette PNG of the same picture (within
    a few levels of 255 in each channel, by Pillow's maximum-coverage quantizer) is about a third
    of matplotlib's RGBA PNG, and the same from run to run.
    """
    from PIL import Image

    image = Image.frombuffer("RGBA", size, rgba, "raw", "RGBA", 0, 1).convert("RGB")
    image = image.quantize(colors=colours, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.NONE)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", optimize=True)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _savefig_rgba(figure: Any, dpi: float) -> bytes:
    """The figure's pixels as ``savefig`` draws them, RGBA rows from the top."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="rgba", dpi=dpi)
    return buffer.getvalue()


def _flat_artists(value: Any) -> list:
    """The matplotlib artists in ``value``, an artist or a dict, list or tuple of them (nested)."""
    from matplotlib.artist import Artist

    if isinstance(value, Artist):
        return [value]
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, list | tuple):
        return [a for item in value for a in _flat_artists(item)]
    return []


class _Layers:
    r"""Each frame's pixels exactly as ``figure.savefig(format="rgba", dpi=dpi)`` draws them, drawing once
    what no frame changes.

    A figure is drawn element by element (its axes and other artists, in the stable order of their
    zorder), and an axes draws its patch and then its children in the same order. In each element the
    children before the first one that changes from frame to frame (an artist of ``changing``) are
    its *background*, the others its *foreground*. The backgrounds of all elements are drawn once, in
    the order of the figure, with every foreground left out; a frame copies that image and draws the
    foregrounds in order. Each pixel then receives the same drawing operations in the same order as in
    a full drawing, provided no foreground of an element reaches a background of an element drawn
    after it: :meth:`frame` checks that (the boxes of the later backgrounds against the clip box, or
    else the extent, of every foreground artist) and that the background still is what was drawn (no
    background artist changed, no element was added or removed, no axes moved or changed its limits),
    and draws the whole figure with ``savefig`` in any frame where one of these fails.
    """

    _PAD = 2.0  # pixels of antialiasing around a box

    def __init__(self, figure: Any, changing: list, dpi: float):
        from matplotlib.axes import Axes
        from matplotlib.axis import Axis
        from matplotlib.backends.backend_agg import RendererAgg

        self.figure, self.dpi = figure, dpi
        self.width, self.height = (int(v) for v in figure.get_size_inches() * dpi)
        self.full_draws = 0
        ids = {id(a) for a in changing}
        self.elements = sorted((a for a in figure.get_children() if a is not figure.patch),
                               key=lambda a: a.get_zorder())
        self.fast = not getattr(figure, "subfigs", None)
        self.foreground: list[list] = []
        self.background: list[list] = []
        for element in self.elements:
            if isinstance(element, Axes):
                children = self._axes_children(element)
                first = next((i for i, a in enumerate(children) if id(a) in ids), len(children))
                self.background.append(children[:first])
                self.foreground.append(children[first:])
            elif id(element) in ids:
                self.background.append([])
                self.foreground.append([element])
            else:
                self.background.append([element])
                self.foreground.append([])
        self.axes_state = self._axes_state()
        self.children = self._children()
        self.leaves = [a for part in self.background for top in part
                       for a in ([top] if isinstance(top, Axis) else top.findobj())]
        # Left out of the drawing, not made invisible: what depends on their visibility (the place of
        # a title, say) stays as in a full drawing.
        hidden = [a for part in self.foreground for a in part]
        for artist in hidden:
            artist.draw = _draw_nothing
        try:
            self.image = _savefig_rgba(figure, dpi)
        finally:
            for artist in hidden:
                del artist.draw
        # An empty text is never drawn, so it stays stale; it is unchanged while it stays empty.
        from matplotlib.text import Text

        self.blank = [a for a in self.leaves if a.stale]
        self.leaves = [a for a in self.leaves if not a.stale]
        self.fast = self.fast and all(isinstance(a, Text) and not a.get_text() for a in self.blank)
        self.renderer = RendererAgg(self.width, self.height, dpi)
        self.boxes = [self._background_box(element, part) for element, part in zip(self.elements, self.background,
                                                                                    strict=True)]

    @staticmethod
    def _axes_children(axes: Any) -> list:
        """An axes' children in the order ``Axes.draw`` draws them (the patch first, drawn in any case)."""
        from operator import attrgetter

        children = [a for a in axes.get_children() if a is not axes.patch]
        if not (axes.axison and axes._frameon):
            children = [a for a in children if a not in axes.spines.values()]
        if not axes.axison:
            children = [a for a in children if a not in axes._axis_map.values()]
        return sorted(children, key=attrgetter("zorder"))

    def _axes_state(self) -> list:
        from matplotlib.axes import Axes

        return [(tuple(e.viewLim.bounds), tuple(e.bbox.bounds), e.get_axes_locator(), e._rasterization_zorder)
                for e in self.elements if isinstance(e, Axes)]

    def _children(self) -> list:
        return [[id(a) for a in e.get_children()] for e in [self.figure, *self.elements]]

    def _background_box(self, element: Any, part: list):
        from matplotlib.transforms import Bbox

        if not part:
            return None
        from matplotlib.axes import Axes

        with _dpi(self.figure, self.dpi):
            boxes = [a.get_tightbbox(self.renderer) for a in [element, *part]]
            if isinstance(element, Axes):
                boxes.append(element.bbox)
        boxes = [b for b in boxes if b is not None and np.all(np.isfinite(b.extents)) and b.width >= 0]
        return Bbox.union(boxes).padded(self._PAD) if boxes else None

    def _reaches_later_background(self, i: int, artist: Any) -> bool:
        later = [b for b in self.boxes[i + 1:] if b is not None]
        if not later:
            return False
        clip = artist.get_clip_box() if artist.get_clip_on() else None
        box = clip if clip is not None else artist.get_window_extent(self.renderer)
        box = box.padded(self._PAD)
        return any(box.x0 < b.x1 and b.x0 < box.x1 and box.y0 < b.y1 and b.y0 < box.y1 for b in later)

    def _background_holds(self) -> bool:
        return (self.fast and self._children() == self.children and self._axes_state() == self.axes_state
                and not any(a.stale for a in self.leaves) and not any(a.get_text() for a in self.blank))

    def frame(self) -> bytes:
        """The pixels of the frame the figure now shows, RGBA rows from the top."""
        if self._background_holds():
            pixels = np.asarray(self.renderer.buffer_rgba())
            pixels.reshape(-1)[:] = np.frombuffer(self.image, np.uint8)
            with _dpi(self.figure, self.dpi):
                exact = True
                for i, part in enumerate(self.foreground):
                    for artist in part:
                        if self._reaches_later_background(i, artist):
                            exact = False
                            break
                    if not exact:
                        break
                if exact:
                    for part in self.foreground:
                        for artist in part:
                            artist.draw(self.renderer)
                    return pixels.tobytes()
        self.full_draws += 1
        return _savefig_rgba(self.figure, self.dpi)


def _draw_nothing(renderer: Any) -> None:
    """An artist's ``draw`` while the background is drawn without it."""


class _dpi:
    """Context in which ``figure.dpi`` is ``dpi``, as ``savefig`` sets it while it draws."""

    def __init__(self, figure: Any, dpi: float):
        self.figure, self.dpi = figure, dpi

    def __enter__(self):
        self.old = self.figure.dpi
        self.figure.dpi = self.dpi

    def __exit__(self, *exc):
        self.figure.dpi = self.old


def _palette_writer(fps: float, artists: Any):
    """Matplotlib's HTML writer with embedded frames, each drawn by :class:`_Layers` (the artists that
    change being ``artists``) and stored as a palette PNG (:func:`_palette_png`), in one encoding.

    Matplotlib's own writer saves each frame with ``savefig`` as an RGBA PNG: it draws the whole
    figure, and decoding the PNG to quantize it would encode and decode every frame once more for
    the same pixels.
    """
    from matplotlib.animation import HTMLWriter

    class PaletteFrames(HTMLWriter):
        layers: _Layers | None = None

        def grab_frame(self, **savefig_kwargs):
            if self.layers is None:
                self.layers = _Layers(self.fig, _flat_artists(artists), self.dpi)
            rgba = self.layers.frame()
            size = (self.layers.width, self.layers.height)
            if len(rgba) != 4 * size[0] * size[1]:
                raise RuntimeError(f"a frame of {len(rgba)} bytes is not {size[0]} x {size[1]} RGBA pixels")
            self._saved_frames.append(_palette_png(rgba, size))

    return PaletteFrames(fps=fps, embed_frames=True, default_mode="once")


# ----------------------------------------------------------------------------- helpers

_GREEK = {"alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "theta": "θ", "ell": "ℓ", "mu": "μ",
          "pi": "π", "sigma": "σ", "nabla": "∇", "mid": "|", "log": "log"}


def plain_text(label: str) -> str:
    r"""A matplotlib label without TeX, for the caption (which the book's MathJax does not typeset).

    ``$...$`` is dropped, the commands in ``_GREEK`` become their letters (``\sigma`` gives σ) and
    others lose their backslash; braces, ``^`` and ``_`` go.

    Examples
    --------
    >>> plain_text(r"$\sigma$"), plain_text(r"time $t$ (s)")
    ('σ', 'time t (s)')
    """
    text = re.sub(r"\\([A-Za-z]+)", lambda m: _GREEK.get(m.group(1), m.group(1)), label.replace("$", ""))
    return re.sub(r"[{}^_]", "", text)



def _figure(size: tuple[float, float], n_axes: int = 1, **subplots):
    """A figure outside pyplot (so a notebook shows it only as a player) with ``n_axes`` axes."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, layout="constrained")
    axes = figure.subplots(1, n_axes, squeeze=False, **subplots)[0]
    return figure, list(axes)


def _series(values: dict, name: str, length: int) -> dict[str, np.ndarray]:
    """``values`` as float arrays of shape (length,) or (length, n), checked."""
    if not isinstance(values, dict) or not values:
        raise TypeError(f"{name} must be a non-empty dict of label -> array, got {type(values).__name__}")
    out = {}
    for label, series in values.items():
        arr = as_float_array(series, f"{name}[{label!r}]")
        if arr.ndim not in (1, 2) or arr.shape[0] != length:
            raise ValueError(
                f"{name}[{label!r}] must have shape ({length},) or ({length}, n), one row per frame; "
                f"got shape {arr.shape}"
            )
        out[str(label)] = arr
    return out


# ----------------------------------------------------------------------------- the pendulum


def rod_ends(theta) -> tuple[np.ndarray, np.ndarray]:
    r"""The free end :math:`(\sin\theta, \cos\theta)` of a rod of length 1 at angle :math:`\theta` from upright."""
    theta = np.asarray(theta, float)
    return np.sin(theta), np.cos(theta)


def pendulum_player(
    angles: dict[str, Any],
    times,
    *,
    name: str,
    caption: str,
    alt: str,
    trace: dict[str, Any] | None = None,
    trace_label: str | None = None,
    still: int = 0,
    interval: int = 100,
) -> Player:
    r"""The pendulum drawn as rods, beside a trace of a quantity over time.

    Frame :math:`k` shows, for each entry of ``angles``, a rod of length 1 from the pivot
    at the angle :math:`\theta_k` (measured from upright, as in :mod:`lib.pendulum`: the
    free end is at :math:`(\sin\theta_k, \cos\theta_k)`), and in the second panel each
    series of ``trace`` from time 0 up to :math:`t_k`.

    Parameters
    ----------
    angles : dict of str to array_like, each of shape (F,) or (F, n)
        The angle at each frame time, by label; a 2-d entry draws ``n`` rods (sampled paths)
        in one colour, thinner.
    times : array_like, shape (F,)
        The time :math:`t_k` of each frame, increasing.
    name, caption, alt
        As for :class:`Player`.
    trace : dict of str to array_like, each of shape (F,) or (F, n), optional
        The series of the right panel, by label (by default the angles themselves).
    trace_label : str, optional
        The label of the right panel's vertical axis (by default the angle, in rad).
    still, interval
        As for :class:`Player`.

    Returns
    -------
    Player
        Its ``artists`` hold ``"rods"`` (a dict of label to the list of ``Line2D`` rods) and
        ``"traces"`` (a dict of label to the list of ``Line2D`` traces), and ``"marker"`` (the
        vertical line at :math:`t_k`).
    """
    trace_label = r"angle $\theta$ (rad)" if trace_label is None else trace_label
    times = as_float_array(times, "times", shape=(None,))
    if times.size == 0 or np.any(np.diff(times) <= 0):
        raise ValueError("times must be a non-empty increasing array of frame times")
    n = times.size
    angles = _series(angles, "angles", n)
    trace = angles if trace is None else _series(trace, "trace", n)
    colours = {label: PALETTE[i % len(PALETTE)] for i, label in enumerate(dict.fromkeys([*angles, *trace]))}

    figure, (ax_rod, ax_trace) = _figure((8.0, 3.4), 2, width_ratios=[1, 1.5])
    ax_rod.set(xlim=(-1.25, 1.25), ylim=(-1.25, 1.25), aspect="equal", xticks=[], yticks=[])
    ax_rod.grid(False)
    for spine in ax_rod.spines.values():
        spine.set_visible(False)
    ax_rod.add_patch(_circle())
    ax_rod.plot([0], [0], "o", color="0.2", ms=4)
    rods: dict[str, list] = {}
    for label, series in angles.items():
        many = series.ndim == 2
        count = series.shape[1] if many else 1
        style = {"lw": 1.0, "alpha": 0.45} if many else {"lw": 2.6}
        rods[label] = [ax_rod.plot([0, 0], [0, 1], color=colours[label], solid_capstyle="round", **style)[0]
                       for _ in range(count)]
        rods[label][0].set_label(label)
    ax_rod.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=8, ncol=1)

    lo = min(float(np.min(s)) for s in trace.values())
    hi = max(float(np.max(s)) for s in trace.values())
    pad = 0.05 * (hi - lo) or 0.5
    ax_trace.set(xlim=(times[0], times[-1]), ylim=(lo - pad, hi + pad), xlabel="time $t$ (s)", ylabel=trace_label)
    traces: dict[str, list] = {}
    for label, series in trace.items():
        many = series.ndim == 2
        count = series.shape[1] if many else 1
        style = {"lw": 0.7, "alpha": 0.45} if many else {"lw": 1.8}
        ax_trace.plot(times, series, color=colours[label], lw=style["lw"], alpha=0.18)
        traces[label] = [ax_trace.plot([], [], color=colours[label], **style)[0] for _ in range(count)]
    marker = ax_trace.axvline(times[0], color="0.5", lw=0.8)
    title = ax_rod.set_title(" ", fontsize=10, y=-0.12)

    def draw(k: int) -> None:
        for label, series in angles.items():
            column = series[k] if series.ndim == 2 else series[k : k + 1]
            x, y = rod_ends(column)
            for line, xi, yi in zip(rods[label], x, y, strict=True):
                line.set_data([0.0, xi], [0.0, yi])
        for label, series in trace.items():
            block = series[: k + 1].reshape(k + 1, -1)
            for j, line in enumerate(traces[label]):
                line.set_data(times[: k + 1], block[:, j])
        marker.set_xdata([times[k], times[k]])
        title.set_text(f"t = {times[k]:.2f} s")

    labels = [f"t = {t:.2f} s" for t in times]
    artists = {"rods": rods, "traces": traces, "marker": marker, "title": title}
    return Player(name, figure, draw, n, artists, alt=alt, caption=caption, frame_labels=labels,
                  interval=interval, still=still)


def _circle():
    from matplotlib.patches import Circle

    return Circle((0, 0), 1.0, fill=False, ls=":", lw=0.8, color="0.6")


# ----------------------------------------------------------------------------- dynamic programming


def backward_recursion_player(
    V,
    policy,
    *,
    action_names: list[str],
    name: str,
    caption: str,
    alt: str,
    states=None,
    state_label: str = "state",
    value_label: str | None = None,
    still: int | None = None,
    interval: int = 600,
) -> Player:
    r"""The backward recursion of dynamic programming, stepped from the deadline :math:`t = K` to :math:`t = 0`.

    Frame :math:`j = 0, \dots, K` shows stage :math:`t = K - j`: on the left the table of
    optimal actions :math:`\pi^*_{t'}(x)` filled in for :math:`t' \ge t` (blank for the
    stages the recursion has not reached), on the right :math:`V_t(x)` over the states,
    drawn over the faint curves of every stage.

    Parameters
    ----------
    V : array_like, shape (K + 1, S)
        :math:`V_0, \dots, V_K`, as :func:`lib.dp.backward_recursion` returns them.
    policy : array_like of int, shape (K, S)
        :math:`\pi^*_t(x)`, action indices.
    action_names : list of str
        A name for each action index, in index order.
    name, caption, alt, interval
        As for :class:`Player`.
    states : array_like, shape (S,), optional
        The states' values on the axes (``0 … S - 1`` by default).
    state_label, value_label : str, optional
        Axis labels (by default "state" and the cost-to-go).
    still : int, optional
        The printed frame; by default the last (:math:`t = 0`, the whole table).

    Returns
    -------
    Player
        ``artists``: ``"table"`` (the ``AxesImage`` of the table, masked where not yet
        filled), ``"value"`` (the ``Line2D`` of :math:`V_t`), ``"title"``.
    """
    value_label = r"cost-to-go $V_t$" if value_label is None else value_label
    V = as_float_array(V, "V")
    if V.ndim != 2 or V.shape[0] < 2:
        raise ValueError(f"V must have shape (K + 1, S) with K >= 1, got shape {V.shape}")
    K, n_s = V.shape[0] - 1, V.shape[1]
    policy = np.asarray(policy)
    if policy.shape != (K, n_s) or not np.issubdtype(policy.dtype, np.integer):
        raise ValueError(f"policy must be an integer array of shape ({K}, {n_s}) to match V, got "
                         f"{policy.dtype} with shape {policy.shape}")
    n_a = len(action_names)
    if policy.size and (policy.min() < 0 or policy.max() >= n_a):
        raise ValueError(f"policy must hold action indices in 0 … {n_a - 1} (one name each in action_names)")
    states = np.arange(n_s, dtype=float) if states is None else as_float_array(states, "states", shape=(n_s,))
    from matplotlib.colors import ListedColormap

    figure, (ax_pi, ax_v) = _figure((8.0, 3.4), 2)
    cmap = ListedColormap([PALETTE[(2, 0, 1, 4, 3, 5)[a % 6]] for a in range(n_a)]).with_extremes(bad="white")
    blank = np.ma.masked_all((n_s, K))
    table = ax_pi.imshow(blank, origin="lower", cmap=cmap, vmin=-0.5, vmax=n_a - 0.5, aspect="auto",
                         extent=(-0.5, K - 0.5, states[0] - 0.5, states[-1] + 0.5), interpolation="nearest")
    ax_pi.set(xlabel="time t", ylabel=state_label, title=r"optimal action $\pi^*_t$")
    ax_pi.grid(False)
    for a, action in enumerate(action_names):
        ax_pi.plot([], [], "s", color=cmap(a), label=action)
    ax_pi.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=9)
    frontier = ax_pi.axvline(K - 0.5, color="0.2", lw=1.2)
    for t in range(K + 1):
        ax_v.plot(states, V[t], color="0.8", lw=0.8)
    (value,) = ax_v.plot(states, V[K], "o-", color=PALETTE[0], ms=4)
    span = float(V.max() - V.min()) or 1.0
    ax_v.set(xlabel=state_label, ylabel=value_label, ylim=(V.min() - 0.05 * span, V.max() + 0.05 * span))
    title = ax_v.set_title(" ", fontsize=11)

    def draw(j: int) -> None:
        t = K - j
        shown = np.ma.masked_all((n_s, K))
        shown[:, t:] = policy[t:].T
        table.set_data(shown)
        frontier.set_xdata([t - 0.5, t - 0.5])
        value.set_ydata(V[t])
        title.set_text(f"$V_{{{t}}}$" + (" = terminal cost" if t == K else ""))

    labels = [f"t = {K - j}" for j in range(K + 1)]
    artists = {"table": table, "value": value, "title": title, "frontier": frontier}
    return Player(name, figure, draw, K + 1, artists, alt=alt, caption=caption, frame_labels=labels,
                  interval=interval, still=K if still is None else still)


# ----------------------------------------------------------------------------- the gridworld


def _episode(traj, index: int, label: str) -> tuple[np.ndarray, np.ndarray]:
    """The live part of episode ``index`` of ``traj``: states (L + 1,) and actions (L,)."""
    from .mdp import Trajectories

    if not isinstance(traj, Trajectories) or not traj.indexed:
        raise TypeError(f"episodes[{label!r}] must be Trajectories of state indices (from lib.sample_trajectories)")
    index = check_integer(index, "index")
    if index >= traj.n:
        raise ValueError(f"index must be an episode of episodes[{label!r}], in 0 … {traj.n - 1}, got {index}")
    steps = int(traj.mask[index].sum())
    return traj.states[index, : steps + 1].astype(int), traj.actions[index, :steps].astype(int)


def gridworld_episodes_player(
    episodes: dict[str, Any],
    *,
    name: str,
    caption: str,
    alt: str,
    index: int = 0,
    size: int = 4,
    goal: int | None = None,
    start: int | None = 0,
    still: int | None = None,
    interval: int = 500,
) -> Player:
    r"""Episodes on the gridworld played out step by step, one panel per episode.

    Frame :math:`t` shows, in each panel, the agent in :math:`s_t` and the path so far; for
    :math:`t \ge 1` also the intended move, an arrow from :math:`s_{t-1}` in the direction
    of :math:`a_{t-1}`, and the move that happened, a line from :math:`s_{t-1}` to
    :math:`s_t`, dashed where the agent slipped (:math:`s_t \ne \text{move}(s_{t-1}, a_{t-1})`).
    The whole path stays faint in the background, so the first frame shows it too. An
    episode that has ended (the goal reached) stays in its last state.

    Parameters
    ----------
    episodes : dict of str to Trajectories
        By panel title, trajectories of the gridworld (from :func:`lib.mdp.sample_trajectories`);
        episode ``index`` of each is shown.
    name, caption, alt, interval
        As for :class:`Player`.
    index : int
        The episode shown from each batch.
    size : int
        The grid's side (4 in the lecture).
    goal, start : int, optional
        Goal and start cells, as for :func:`lib.grid.draw_grid`.
    still : int, optional
        The printed frame; by default the last.

    Returns
    -------
    Player
        ``artists`` by panel title: ``"agent"``, ``"trail"``, ``"moved"`` (``Line2D``),
        ``"intended"`` (a ``Quiver`` with one arrow) and ``"title"``.
    """
    from .grid import ARROWS, MOVES, coords, draw_grid, move

    if not isinstance(episodes, dict) or not episodes:
        raise TypeError("episodes must be a non-empty dict of title -> Trajectories")
    size = check_integer(size, "size", minimum=2)
    paths = {str(k): _episode(v, index, k) for k, v in episodes.items()}
    for label, (states, _) in paths.items():
        if states.max() >= size * size:
            raise ValueError(f"episodes[{label!r}] leaves the {size} x {size} grid")
    n_frames = max(len(states) for states, _ in paths.values())
    figure, axes = _figure((8.0, 4.2), len(paths))
    artists: dict[str, dict[str, Any]] = {}
    for ax, (label, (states, _)) in zip(axes, paths.items(), strict=True):
        draw_grid(ax, size, goal, start)
        rows, cols = np.array([coords(s, size) for s in states]).T
        ax.plot(cols, rows, color="0.75", lw=3, solid_capstyle="round", zorder=1)
        (trail,) = ax.plot([], [], color=PALETTE[0], lw=2, zorder=2)
        (moved,) = ax.plot([], [], color=PALETTE[1], lw=2, zorder=3)
        intended = ax.quiver([cols[0]], [rows[0]], [0.0], [0.0], angles="xy", scale_units="xy", scale=1,
                             color=PALETTE[4], width=0.02, zorder=4)
        (agent,) = ax.plot([cols[0]], [rows[0]], "o", color=PALETTE[1], ms=12, zorder=5)
        title = ax.set_title(" ", fontsize=10)
        artists[label] = {"agent": agent, "trail": trail, "moved": moved, "intended": intended, "title": title,
                          "panel": label}

    def draw(t: int) -> None:
        for label, (states, actions) in paths.items():
            parts = artists[label]
            k = min(t, len(states) - 1)
            rows, cols = np.array([coords(s, size) for s in states[: k + 1]]).T
            parts["trail"].set_data(cols, rows)
            parts["agent"].set_data([cols[-1]], [rows[-1]])
            if k == 0:
                parts["moved"].set_data([], [])
                parts["intended"].set_visible(False)
                parts["title"].set_text(f"{label}\nt = 0: start in {states[0]}")
                continue
            before, action = int(states[k - 1]), int(actions[k - 1])
            r0, c0 = coords(before, size)
            dr, dc = MOVES[action]
            parts["intended"].set_offsets([[c0, r0]])
            parts["intended"].set_UVC([0.45 * dc], [0.45 * dr])
            parts["intended"].set_visible(True)
            slipped = int(states[k]) != move(before, action, size)
            parts["moved"].set_data([c0, cols[-1]], [r0, rows[-1]])
            parts["moved"].set_linestyle("--" if slipped else "-")
            what = f"slipped to {states[k]}" if slipped else f"moved to {states[k]}"
            parts["title"].set_text(f"{label}\nt = {k}: {ARROWS[action]} from {before}, {what}")

    labels = [f"t = {t}" for t in range(n_frames)]
    return Player(name, figure, draw, n_frames, artists, alt=alt, caption=caption, frame_labels=labels,
                  interval=interval, still=n_frames - 1 if still is None else still)


# ----------------------------------------------------------------------------- policies


def policy_slider_player(
    parameter,
    actions,
    densities,
    scores: dict[str, Any],
    *,
    name: str,
    caption: str,
    alt: str,
    parameter_label: str | None = None,
    action_label: str | None = None,
    density_label: str | None = None,
    score_label: str | None = None,
    score_limits: tuple[float, float] | None = None,
    still: int = 0,
    interval: int = 300,
) -> Player:
    r"""A slider over a policy parameter: the action distribution and its score, together.

    Frame :math:`k` shows, for the parameter value :math:`p_k`, the density (or
    probabilities) over the actions on the left, over the faint curves of every :math:`p`,
    and on the right each component of the score :math:`\nabla_\theta \log \pi_\theta(a)`
    as a function of the action.

    Parameters
    ----------
    parameter : array_like, shape (F,)
        The parameter value of each frame.
    actions : array_like, shape (A,)
        The actions at which the density and the scores are given.
    densities : array_like, shape (F, A)
        :math:`\pi(a \mid s)` for each frame and action.
    scores : dict of str to array_like, each of shape (F, A)
        Components of the score, by label.
    name, caption, alt, still, interval
        As for :class:`Player`.
    parameter_label, action_label, density_label, score_label : str, optional
        Labels, in matplotlib's mathtext (by default σ, the action, the density and the score);
        the caption gives the parameter's label as plain text (:func:`plain_text`).
    score_limits : (float, float), optional
        The vertical range of the score panel (by default all the data).

    Returns
    -------
    Player
        ``artists``: ``"density"`` (``Line2D``), ``"scores"`` (dict of label to ``Line2D``), ``"title"``.
    """
    parameter_label = r"$\sigma$" if parameter_label is None else parameter_label
    action_label = r"action $a$" if action_label is None else action_label
    density_label = r"density $\pi_\theta(a \mid s)$" if density_label is None else density_label
    score_label = r"score $\nabla_\theta \log \pi_\theta(a \mid s)$" if score_label is None else score_label
    parameter = as_float_array(parameter, "parameter", shape=(None,))
    n = parameter.size
    if n == 0:
        raise ValueError("parameter must hold at least one value")
    actions = as_float_array(actions, "actions", shape=(None,))
    densities = as_float_array(densities, "densities", shape=(n, actions.size))
    scores = {k: as_float_array(v, f"scores[{k!r}]", shape=(n, actions.size)) for k, v in scores.items()}
    if not scores:
        raise ValueError("scores must hold at least one component")
    figure, (ax_p, ax_s) = _figure((8.0, 3.4), 2)
    for row in densities:
        ax_p.plot(actions, row, color="0.85", lw=0.8)
    (density,) = ax_p.plot(actions, densities[0], color=PALETTE[0], lw=2.2)
    ax_p.set(xlabel=action_label, ylabel=density_label, xlim=(actions[0], actions[-1]),
             ylim=(0, 1.05 * densities.max()))
    lines = {}
    for i, (label, values) in enumerate(scores.items()):
        (lines[label],) = ax_s.plot(actions, values[0], color=PALETTE[(i + 1) % len(PALETTE)], label=label)
    ax_s.axhline(0, color="0.5", lw=0.8)
    every = np.concatenate([v.ravel() for v in scores.values()])
    lo, hi = score_limits if score_limits is not None else (every.min(), every.max())
    ax_s.set(xlabel=action_label, ylabel=score_label, xlim=(actions[0], actions[-1]), ylim=(lo, hi))
    ax_s.legend(fontsize=9, loc="upper center")
    title = figure.suptitle(" ", fontsize=11)

    def draw(k: int) -> None:
        density.set_ydata(densities[k])
        for label, values in scores.items():
            lines[label].set_ydata(values[k])
        title.set_text(f"{parameter_label} = {parameter[k]:.3g}")

    labels = [f"{plain_text(parameter_label)} = {p:.3g}" for p in parameter]
    artists = {"density": density, "scores": lines, "title": title}
    return Player(name, figure, draw, n, artists, alt=alt, caption=caption, frame_labels=labels,
                  interval=interval, still=still)


# ----------------------------------------------------------------------------- estimators


def _law_moments(values: np.ndarray, probs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of each row's discrete law."""
    mean = np.sum(probs * values, axis=1)
    var = np.sum(probs * (values - mean[:, None]) ** 2, axis=1)
    return mean, np.sqrt(np.maximum(var, 0.0))


def estimator_law_player(
    parameter,
    laws: dict[str, tuple[Any, Any]],
    exact,
    *,
    name: str,
    caption: str,
    alt: str,
    parameter_label: str | None = None,
    value_label: str = "value of the one-sample estimate",
    still: int = 0,
    interval: int = 300,
) -> Player:
    r"""A slider over a parameter: the exact law of one-sample estimators against the exact value.

    Frame :math:`k` shows, for each estimator, its discrete law at :math:`p_k` as stems
    (value, probability), with the exact value as a dashed line; on the right the standard
    deviation of each law as a function of the parameter, with the current :math:`p_k` marked.

    Parameters
    ----------
    parameter : array_like, shape (F,)
        The parameter value of each frame, increasing.
    laws : dict of str to (values, probabilities)
        By label, two arrays of shape (F, n): the values the estimate takes and their
        probabilities (each row sums to 1).
    exact : array_like, shape (F,)
        The exact value being estimated, at each parameter value.
    name, caption, alt, still, interval
        As for :class:`Player`.
    parameter_label, value_label : str, optional
        Labels (by default θ, and the value of the estimate); the caption gives the parameter's
        label as plain text (:func:`plain_text`).

    Returns
    -------
    Player
        ``artists``: ``"stems"`` (dict of label to ``Line2D``, the stems as segments
        separated by NaN), ``"tops"`` (dict of label to ``Line2D`` markers), ``"exact"``,
        ``"spread"`` (dict of label to the ``Line2D`` marker on the standard deviation), ``"title"``.
    """
    from ._checks import check_distribution

    parameter_label = r"$\theta$" if parameter_label is None else parameter_label
    parameter = as_float_array(parameter, "parameter", shape=(None,))
    n = parameter.size
    if n == 0 or np.any(np.diff(parameter) <= 0):
        raise ValueError("parameter must be a non-empty increasing array")
    exact = as_float_array(exact, "exact", shape=(n,))
    checked = {}
    for label, pair in laws.items():
        if not isinstance(pair, tuple) or len(pair) != 2:
            raise TypeError(f"laws[{label!r}] must be a pair (values, probabilities)")
        values = as_float_array(pair[0], f"laws[{label!r}] values", shape=(n, None))
        probs = as_float_array(pair[1], f"laws[{label!r}] probabilities", shape=values.shape)
        checked[label] = values, check_distribution(probs, f"laws[{label!r}] probabilities", "each row")
    if not checked:
        raise ValueError("laws must hold at least one estimator")
    figure, (ax_law, ax_sd) = _figure((8.0, 3.4), 2, width_ratios=[1.4, 1])
    every = np.concatenate([v.ravel() for v, _ in checked.values()] + [exact])
    pad = 0.05 * float(np.ptp(every) or 1.0)
    ax_law.set(xlim=(every.min() - pad, every.max() + pad), ylim=(0, 1.08), xlabel=value_label,
               ylabel="probability")
    stems, tops, spread = {}, {}, {}
    for i, (label, (values, probs)) in enumerate(checked.items()):
        colour = PALETTE[i % len(PALETTE)]
        (stems[label],) = ax_law.plot([], [], color=colour, lw=3 - i, alpha=0.8)
        (tops[label],) = ax_law.plot([], [], "o", color=colour, ms=8 - 2 * i, label=label)
        _, sd = _law_moments(values, probs)
        ax_sd.plot(parameter, sd, color=colour)
        (spread[label],) = ax_sd.plot([parameter[0]], [sd[0]], "o", color=colour, ms=6)
    exact_line = ax_law.axvline(exact[0], color=PALETTE[7], ls="--", lw=1, label="exact gradient")
    ax_law.legend(fontsize=9, loc="upper right")
    ax_sd.set(xlabel=parameter_label, ylabel="standard deviation", xlim=(parameter[0], parameter[-1]))
    title = ax_law.set_title(" ", fontsize=11)
    spreads = {label: _law_moments(v, p)[1] for label, (v, p) in checked.items()}

    def draw(k: int) -> None:
        for label, (values, probs) in checked.items():
            xs = np.column_stack([values[k], values[k], np.full(values.shape[1], np.nan)]).ravel()
            ys = np.column_stack([np.zeros(values.shape[1]), probs[k], np.full(values.shape[1], np.nan)]).ravel()
            stems[label].set_data(xs, ys)
            tops[label].set_data(values[k], probs[k])
            spread[label].set_data([parameter[k]], [spreads[label][k]])
        exact_line.set_xdata([exact[k], exact[k]])
        title.set_text(f"{parameter_label} = {parameter[k]:.2f}")

    labels = [f"{plain_text(parameter_label)} = {p:.2f}" for p in parameter]
    artists = {"stems": stems, "tops": tops, "exact": exact_line, "spread": spread, "title": title}
    return Player(name, figure, draw, n, artists, alt=alt, caption=caption, frame_labels=labels,
                  interval=interval, still=still)


# ----------------------------------------------------------------------------- REINFORCE


def reinforce_grid_player(
    iterations,
    probs,
    values,
    returns,
    *,
    name: str,
    caption: str,
    alt: str,
    optimum: float | None = None,
    goal: int | None = None,
    start: int | None = 0,
    value_label: str | None = None,
    still: int | None = None,
    interval: int = 300,
) -> Player:
    r"""REINFORCE on the gridworld, iteration by iteration: the policy, its values, the learning curve.

    Frame :math:`k` shows the iterate :math:`\theta_{i_k}` of iteration :math:`i_k`: on the
    left its state values as colours and numbers, with an arrow per action of length
    proportional to :math:`\pi_\theta(a \mid s)` (as :func:`lib.grid.draw_policy`); on the
    right the learning curve up to iteration :math:`i_k`.

    Parameters
    ----------
    iterations : array_like of int, shape (F,)
        The iteration :math:`i_k` of each frame, increasing, within ``0 … len(returns) - 1``.
    probs : array_like, shape (F, S, A)
        :math:`\pi_{\theta_{i_k}}(a \mid s)`.
    values : array_like, shape (F, S)
        The state values of each iterate.
    returns : array_like, shape (K + 1,)
        The learning curve: the return of every iterate :math:`0, \dots, K`.
    name, caption, alt, interval
        As for :class:`Player`.
    optimum : float, optional
        The optimal return, drawn as a line.
    goal, start : int, optional
        As for :func:`lib.grid.draw_grid`.
    value_label : str, optional
        The label of the colour scale (by default the values of the iterate's policy).
    still : int, optional
        The printed frame; by default the last.

    Returns
    -------
    Player
        ``artists``: ``"values"`` (``AxesImage``), ``"numbers"`` (list of ``Text``, one per
        cell), ``"arrows"`` (a ``Quiver`` with an arrow per cell and action, in the order
        ``(s, a)``), ``"curve"`` (``Line2D``), ``"title"``.
    """
    from .grid import MOVES, _size, coords, draw_grid

    value_label = r"$V^{\pi_\theta}_0(s)$" if value_label is None else value_label
    iterations = np.asarray(iterations)
    if iterations.ndim != 1 or not np.issubdtype(iterations.dtype, np.integer) or iterations.size == 0:
        raise ValueError("iterations must be a non-empty 1-d integer array")
    n = iterations.size
    returns = as_float_array(returns, "returns", shape=(None,))
    if np.any(np.diff(iterations) <= 0) or iterations[0] < 0 or iterations[-1] >= returns.size:
        raise ValueError(f"iterations must increase within 0 … {returns.size - 1} (the iterations of returns)")
    probs = as_float_array(probs, "probs", shape=(n, None, None))
    n_s, n_a = probs.shape[1:]
    if n_a != len(MOVES):
        raise ValueError(f"probs must have one column per grid action ({len(MOVES)}), got {n_a}")
    values = as_float_array(values, "values", shape=(n, n_s))
    size = _size(n_s)
    goal = n_s - 1 if goal is None else goal
    figure, (ax_grid, ax_curve) = _figure((8.0, 3.8), 2, width_ratios=[1, 1.2])
    image = ax_grid.imshow(values[0].reshape(size, size), cmap="viridis", vmin=values.min(), vmax=values.max())
    draw_grid(ax_grid, size, goal, start, labels=False)
    figure.colorbar(image, ax=ax_grid, shrink=0.8, label=value_label)
    cells = np.array([coords(s, size) for s in range(n_s)])
    from matplotlib import patheffects

    outline = [patheffects.withStroke(linewidth=2, foreground="black")]
    numbers = [ax_grid.text(c + 0.45, r + 0.45, "", ha="right", va="bottom", fontsize=7, color="white",
                            path_effects=outline) for r, c in cells]
    X = np.repeat(cells[:, 1], n_a).astype(float)
    Y = np.repeat(cells[:, 0], n_a).astype(float)
    direction = np.array(MOVES, float)
    arrows = ax_grid.quiver(X, Y, np.zeros(X.size), np.zeros(X.size), angles="xy", scale_units="xy", scale=1,
                            color="white", edgecolor="black", linewidth=0.5, width=0.014, headwidth=4,
                            minlength=0, minshaft=0)
    ax_curve.plot(np.arange(returns.size), returns, color="0.85", lw=1)
    (curve,) = ax_curve.plot([], [], color=PALETTE[0], label="return of the iterate")
    if optimum is not None:
        ax_curve.axhline(float(optimum), color=PALETTE[1], ls="--", lw=1, label="optimum")
    ax_curve.set(xlabel="iteration $i$", ylabel="return", xlim=(0, returns.size - 1))
    ax_curve.legend(fontsize=9, loc="lower right")
    title = ax_grid.set_title(" ", fontsize=10)
    live = np.ones(n_s, bool)
    live[goal] = False

    def draw(k: int) -> None:
        image.set_data(values[k].reshape(size, size))
        for s, text in enumerate(numbers):
            text.set_text(f"{values[k, s]:.2f}")
        length = 0.42 * probs[k] * live[:, None]
        hidden = (length <= 0.02).ravel()
        arrows.set_UVC(np.ma.array((length * direction[None, :, 1]).ravel(), mask=hidden),
                       np.ma.array((length * direction[None, :, 0]).ravel(), mask=hidden))
        i = int(iterations[k])
        curve.set_data(np.arange(i + 1), returns[: i + 1])
        title.set_text(f"iteration {i}")

    labels = [f"iteration {int(i)}" for i in iterations]
    artists = {"values": image, "numbers": numbers, "arrows": arrows, "curve": curve, "title": title}
    return Player(name, figure, draw, n, artists, alt=alt, caption=caption, frame_labels=labels,
                  interval=interval, still=n - 1 if still is None else still)
