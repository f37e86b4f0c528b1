// Printing: short blocks (code cells, outputs, figures, formulas, boxes) must not break across
// pages, long ones must. CSS cannot tell short from long, so before printing this marks every
// such block no taller than half a page with the class "print-keep" (book_html.css keeps those
// whole): moving one to the next page leaves its page at least a third full, and a box kept
// whole is never left open and empty at the foot of a page. The book's PDF printer (tests/browser_utils.py) calls markShortBlocks itself with the
// printed page's size, in print layout; a reader's own printing gets the same at "beforeprint".
(() => {
  const BLOCKS = [
    "div.cell", "div.cell_output > .output", "figure", "div.figure", "div.math", "table",
    "div.admonition", "div.proof", "div.highlight", "mjx-container[display='true']",
  ].map((s) => `main ${s}`).join(", ");
  // Half, not two thirds: the heights measured here are those of the screen's fonts and
  // spacing, a little less than the printed ones.
  const KEEP = 0.5;

  function markShortBlocks(pageHeight = 971, pageWidth = 680) {
    const root = document.documentElement;
    const width = root.style.width;
    root.style.width = `${pageWidth}px`;
    const found = [...document.querySelectorAll(BLOCKS)];
    const heights = found.map((el) => el.getBoundingClientRect().height);
    root.style.width = width;
    let kept = 0;
    found.forEach((el, i) => {
      const keep = heights[i] > 0 && heights[i] <= KEEP * pageHeight;
      el.classList.toggle("print-keep", keep);
      kept += keep;
    });
    return { blocks: found.length, kept };
  }

  window.bookPrint = { markShortBlocks };
  window.addEventListener("beforeprint", () => markShortBlocks());
})();
