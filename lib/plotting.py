"""The one figure style of the book.

Every chapter calls :func:`use_book_style` once, so that figures share size, fonts
and a color-blind-safe palette (Okabe and Ito), and stay readable at phone width.
"""

from __future__ import annotations

__all__ = ["PALETTE", "use_book_style", "FIGSIZE", "WIDE"]

PALETTE = (
    "#0072B2",  # blue
    "#D55E00",  # vermillion
    "#009E73",  # bluish green
    "#CC79A7",  # reddish purple
    "#E69F00",  # orange
    "#56B4E9",  # sky blue
    "#F0E442",  # yellow
    "#000000",  # black
)
"""The Okabe–Ito color-blind-safe palette, in the order the book uses it."""

FIGSIZE = (6.0, 3.6)
"""The default figure size in inches, for one panel."""

WIDE = (8.0, 3.4)
"""Figure size for two panels side by side."""


def use_book_style() -> None:
    """Set matplotlib's defaults to the book's style (size, fonts, palette, PNG output)."""
    import matplotlib as mpl

    mpl.rcParams.update(
        {
            "figure.figsize": FIGSIZE,
            "figure.dpi": 100,
            "savefig.dpi": 150,
            "figure.constrained_layout.use": True,
            "font.size": 11,
            "axes.titlesize": 12,
            "axes.labelsize": 11,
            "legend.fontsize": 10,
            "legend.frameon": False,
            "axes.prop_cycle": mpl.cycler(color=list(PALETTE)),
            "axes.spines.top": False,
            "axes.spines.right": False,
            "axes.grid": True,
            "grid.alpha": 0.3,
            "lines.linewidth": 1.8,
            "image.cmap": "viridis",
        }
    )
    try:
        from matplotlib_inline.backend_inline import set_matplotlib_formats
    except ImportError:
        return
    set_matplotlib_formats("png")
