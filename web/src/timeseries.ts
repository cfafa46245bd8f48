// |B| over time: the magnitude of each reading against the fitted field, with the samples
// the fit left out in red and the stretches they form shaded. One pixel column holds the
// least and the greatest of its samples, so a million samples draw as fast as a thousand.

export interface Series {
  /** Readings, `x, y, z` interleaved: calibrated when there is a calibration, else raw. */
  xyz: Float32Array;
  /** The field the magnitude is divided by (1: plotted as read). */
  field: number;
  /** Seconds per sample (empty: the sample's number). */
  times: Float64Array;
  /** Left-out ranges of samples, `[start, end)`. */
  leftOut: [number, number][];
  label: string;
}

export function drawSeries(canvas: HTMLCanvasElement, s: Series): void {
  const ratio = Math.min(2, window.devicePixelRatio || 1);
  const cssWidth = canvas.clientWidth || 600;
  const cssHeight = canvas.clientHeight || 180;
  canvas.width = Math.round(cssWidth * ratio);
  canvas.height = Math.round(cssHeight * ratio);
  const g = canvas.getContext('2d');
  if (!g) return;
  g.setTransform(ratio, 0, 0, ratio, 0, 0);
  g.clearRect(0, 0, cssWidth, cssHeight);
  const n = Math.floor(s.xyz.length / 3);
  if (n === 0) return;
  const magnitude = new Float32Array(n);
  for (let i = 0; i < n; i++) {
    const x = s.xyz[3 * i], y = s.xyz[3 * i + 1], z = s.xyz[3 * i + 2];
    magnitude[i] = Math.sqrt(x * x + y * y + z * z) / s.field;
  }
  const left = new Uint8Array(n);
  for (const [a, b] of s.leftOut) left.fill(1, Math.max(0, a), Math.min(n, b));
  let lo = Infinity, hi = -Infinity;
  for (let i = 0; i < n; i++) {
    if (!Number.isFinite(magnitude[i])) continue;
    lo = Math.min(lo, magnitude[i]);
    hi = Math.max(hi, magnitude[i]);
  }
  if (!(hi > lo)) { lo -= 0.01; hi += 0.01; }
  const pad = { l: 60, r: 10, t: 8, b: 28 };
  const w = cssWidth - pad.l - pad.r, h = cssHeight - pad.t - pad.b;
  const timed = s.times.length === n;
  const t0 = timed ? s.times[0] : 0, t1 = timed ? s.times[n - 1] : n - 1;
  const xOf = (i: number) => pad.l + (((timed ? s.times[i] : i) - t0) / (t1 - t0 || 1)) * w;
  const yOf = (v: number) => pad.t + (1 - (v - lo) / (hi - lo)) * h;

  // Shaded left-out stretches.
  g.fillStyle = 'rgba(208, 32, 32, 0.12)';
  for (const [a, b] of s.leftOut) {
    const x0 = xOf(Math.max(0, a)), x1 = xOf(Math.min(n - 1, b - 1));
    g.fillRect(x0, pad.t, Math.max(1, x1 - x0), h);
  }
  // Per pixel column: the range of kept samples (blue) and of left-out ones (red).
  const columns = Math.max(1, Math.round(w));
  const kept = new Float32Array(columns * 2).fill(NaN);
  const out = new Float32Array(columns * 2).fill(NaN);
  for (let i = 0; i < n; i++) {
    const v = magnitude[i];
    if (!Number.isFinite(v)) continue;
    const c = Math.min(columns - 1, Math.max(0, Math.floor(xOf(i) - pad.l)));
    const into = left[i] ? out : kept;
    if (!(into[2 * c] <= v)) into[2 * c] = v;
    if (!(into[2 * c + 1] >= v)) into[2 * c + 1] = v;
  }
  for (const [into, colour] of [[kept, '#2060d0'], [out, '#d02020']] as const) {
    g.fillStyle = colour;
    for (let c = 0; c < columns; c++) {
      if (Number.isNaN(into[2 * c])) continue;
      const y0 = yOf(into[2 * c + 1]), y1 = yOf(into[2 * c]);
      g.fillRect(pad.l + c, y0 - 1, 1.5, Math.max(2, y1 - y0 + 1));
    }
  }
  // Axes and labels.
  g.strokeStyle = '#888';
  g.lineWidth = 1;
  g.strokeRect(pad.l, pad.t, w, h);
  g.fillStyle = '#333';
  g.font = '11px system-ui, sans-serif';
  g.textAlign = 'right';
  g.textBaseline = 'middle';
  for (const v of [lo, (lo + hi) / 2, hi]) g.fillText(v.toPrecision(3), pad.l - 4, yOf(v));
  g.textAlign = 'center';
  g.textBaseline = 'top';
  // Times from the first sample's: a log's clock may count from 1970.
  g.fillText(timed ? 'time, s' : 'sample', pad.l + w / 2, pad.t + h + 6);
  g.textAlign = 'left';
  g.fillText('0', pad.l, pad.t + h + 6);
  g.textAlign = 'right';
  g.fillText(timed ? (t1 - t0).toFixed(1) : String(n - 1), pad.l + w, pad.t + h + 6);
  g.save();
  g.translate(9, pad.t + h / 2);
  g.rotate(-Math.PI / 2);
  g.textAlign = 'center';
  g.fillText(s.label, 0, 0);
  g.restore();
}
