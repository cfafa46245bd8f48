// The HTML report's charts are drawn by plotters, which on wasm32 measures each label with
// a DOM <span> (plotters' font/web.rs). A worker has no DOM: these stand in for the few
// parts it touches, and measure as plotters' native build does (font/naive.rs), so the
// page's report is laid out as the command line's.

/** A label's box, as plotters' naive estimate gives it: 0.7 em per byte, 1.24 em high. */
function measure(style: string, text: string): [number, number] {
  const size = Number(/font-size:\s*([\d.]+)px/.exec(style)?.[1] ?? 12);
  const em = size / 1.24 / 1.24;
  const bytes = new TextEncoder().encode(text).length;
  return [Math.round(em * 0.7 * bytes), Math.round(em) + Math.round(em * 0.24)];
}

class Span {
  textContent = '';
  private style = '';
  setAttribute(name: string, value: string): void {
    if (name === 'style') this.style = value;
  }
  get offsetWidth(): number {
    return measure(this.style, this.textContent)[0];
  }
  get offsetHeight(): number {
    return measure(this.style, this.textContent)[1];
  }
  remove(): void {}
  append(): void {}
}

/** Install the stand-ins where there is no DOM (in the worker). */
export function standInForTextLayout(): void {
  const g = globalThis as Record<string, unknown>;
  if ('document' in g) return;
  // web-sys's `window()` asks `globalThis instanceof Window`.
  g.Window = (globalThis as object).constructor;
  g.HTMLElement = Span;
  const body = new Span();
  g.document = { body, createElement: () => new Span() };
}
