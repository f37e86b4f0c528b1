// MathJax measures the room of each displayed formula once, when it typesets the page, and breaks
// the formula into lines to fit. When the window's width changes (a phone turned, a window
// resized), this measures again and re-breaks every formula, a quarter of a second after the
// last change. window.bookMathReflow says which width the formulas fit and whether a re-break
// is under way (the browser test waits on it).
(() => {
  const state = (window.bookMathReflow = { width: window.innerWidth, pending: false });
  let timer = null;
  window.addEventListener("resize", () => {
    if (window.innerWidth === state.width && !state.pending) return;
    state.pending = true;
    clearTimeout(timer);
    timer = setTimeout(() => {
      const mj = window.MathJax;
      const width = window.innerWidth;
      if (!mj || !mj.startup || !mj.startup.document || !mj._) {
        Object.assign(state, { width, pending: false });
        return;
      }
      const { METRICS } = mj._.core.MathItem.STATE;
      mj.startup.promise
        .then(() => mj.startup.document.rerenderPromise(METRICS))
        .finally(() => {
          state.width = width;
          state.pending = window.innerWidth !== width;
        });
    }, 250);
  });
})();
