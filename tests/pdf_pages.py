"""Read a printed PDF page by page: its text, and measures from images of its pages.

Poppler's ``pdftotext`` reads the text of every page (:func:`page_texts`).

Poppler's ``pdftoppm`` (Debian's ``poppler-utils``) renders every page to a grey-scale image;
each page is then read as rows of pixels inside its content area (the page less its margins,
so the header and footer do not count):

* **how full** a page is: the part of the content area's height above its last row with ink
  (a pixel darker than :data:`INK`);
* **empty frames**: the longest run of rows that cross a frame (a fifth of the row or more is
  the shade of a code cell's, an output's or a box's background, between :data:`INK` and
  :data:`PAPER`) and hold no text (no ink but vertical lines of :data:`VERTICAL_LINE_CM` or
  longer: a frame's edges are not text). A frame whose
  content moved to the next page leaves such a run: its shading with nothing inside. Inside a
  frame that holds code, a run ends at the next line of text, so a run longer than a few lines'
  height means an empty frame.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Grey levels (0 black, 255 white): darker than INK is text or a drawing; lighter than PAPER
#: is the page. Between them lie the pale backgrounds of code cells and outputs.
INK = 160
PAPER = 250
#: Ink that runs down a column this far without a gap is a frame's or a box's edge, not text
#: (a line of text is about 0.5 cm high).
VERTICAL_LINE_CM = 1.0
PDFTOPPM = shutil.which("pdftoppm") or "/usr/bin/pdftoppm"
PDFTOTEXT = shutil.which("pdftotext") or "/usr/bin/pdftotext"


@dataclass(frozen=True)
class PageLayout:
    """What one page's image shows, lengths in centimetres."""

    number: int
    content_height: float
    used_height: float
    longest_empty_frame: float

    @property
    def fullness(self) -> float:
        """The used part of the content area's height, from 0 (blank) to 1."""
        return self.used_height / self.content_height


def page_texts(pdf: bytes) -> list[str]:
    """The text of every page of ``pdf`` (the file's bytes), in page order, as Poppler's ``pdftotext`` reads it.

    Its ``-layout`` mode keeps each page's lines from top to bottom as they are printed, so that a
    page's text ends with its footer.
    """
    if not Path(PDFTOTEXT).exists():
        raise RuntimeError("pdftotext not found: install Debian's poppler-utils (make test does this)")
    proc = subprocess.run([PDFTOTEXT, "-layout", "-enc", "UTF-8", "-", "-"], input=pdf, capture_output=True, check=True)
    pages = proc.stdout.decode("utf-8").split("\f")
    if pages[-1].strip():
        raise RuntimeError(f"pdftotext ended its output with text after the last page break: {pages[-1][:80]!r}")
    return pages[:-1]


def render(pdf: Path, dpi: int, out_dir: Path) -> list[Path]:
    """Render every page of ``pdf`` to a grey-scale PGM image; return the files in page order."""
    if not Path(PDFTOPPM).exists():
        raise RuntimeError("pdftoppm not found: install Debian's poppler-utils (make test does this)")
    subprocess.run([PDFTOPPM, "-r", str(dpi), "-gray", str(pdf), str(out_dir / "page")], check=True)
    return sorted(out_dir.glob("page-*.pgm"), key=lambda p: int(p.stem.split("-")[-1]))


def _read_pgm(path: Path) -> np.ndarray:
    """A binary PGM (P5, 8 bits) as an array of shape (rows, columns)."""
    data = path.read_bytes()
    fields: list[bytes] = []
    pos = 0
    while len(fields) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    if fields[0] != b"P5" or int(fields[3]) != 255:
        raise ValueError(f"{path}: expected an 8-bit binary PGM, got {fields[0]!r} max {fields[3]!r}")
    width, height = int(fields[1]), int(fields[2])
    return np.frombuffer(data[pos + 1:pos + 1 + width * height], dtype=np.uint8).reshape(height, width)


def _without_vertical_lines(ink: np.ndarray, min_length: int) -> np.ndarray:
    """``ink`` (booleans, shape (rows, columns)) less every vertical run of ``min_length`` or more."""
    kept = ink.copy()
    padded = np.zeros((ink.shape[0] + 2, ink.shape[1]), dtype=np.int8)
    padded[1:-1] = ink
    for column in np.flatnonzero(ink.sum(axis=0) >= min_length):
        edges = np.flatnonzero(np.diff(padded[:, column]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            if stop - start >= min_length:
                kept[start:stop, column] = False
    return kept


def page_layout(image: np.ndarray, number: int, dpi: int, margins_cm: dict[str, float]) -> PageLayout:
    """Measure one page image (grey levels, shape (rows, columns)) inside its margins."""
    px_per_cm = dpi / 2.54
    top, bottom = round(margins_cm["top"] * px_per_cm), round(margins_cm["bottom"] * px_per_cm)
    left, right = round(margins_cm["left"] * px_per_cm), round(margins_cm["right"] * px_per_cm)
    box = image[top:image.shape[0] - bottom, left:image.shape[1] - right]
    ink = box < INK
    ink_rows = ink.any(axis=1)
    text_rows = _without_vertical_lines(ink, round(VERTICAL_LINE_CM * px_per_cm)).any(axis=1)
    shade_rows = ((box >= INK) & (box < PAPER)).sum(axis=1) > 0.2 * box.shape[1]
    used = (np.flatnonzero(ink_rows)[-1] + 1) if ink_rows.any() else 0
    longest = run = 0
    for text, shade in zip(text_rows, shade_rows, strict=True):
        run = run + 1 if (shade and not text) else 0
        longest = max(longest, run)
    return PageLayout(number, box.shape[0] / px_per_cm, used / px_per_cm, longest / px_per_cm)


def pdf_layout(pdf: Path, margins_cm: dict[str, float], dpi: int = 50) -> list[PageLayout]:
    """Measure every page of ``pdf`` (numbered from 1)."""
    with tempfile.TemporaryDirectory(prefix="pdf-pages-") as tmp:
        images = render(pdf, dpi, Path(tmp))
        return [page_layout(_read_pgm(p), i, dpi, margins_cm) for i, p in enumerate(images, start=1)]
