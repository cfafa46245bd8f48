// File mode's answer: the verdict and its reasons, the predicted and heading errors, the
// missing directions with the library's advice, and per magnetometer the 3D view and |B|
// over time. Everything shown is read from the library's own JSON document.

import { CloudView } from './sphere';
import { drawSeries } from './timeseries';
import type { Answered, FitDocument, MagnetometerView, Readings } from './protocol';

const percent = (x: number | null | undefined, digits = 2) =>
  typeof x === 'number' && Number.isFinite(x) ? `${(x * 100).toFixed(digits)} %` : '—';

function el<K extends keyof HTMLElementTagNameMap>(tag: K, className?: string, text?: string): HTMLElementTagNameMap[K] {
  const node = document.createElement(tag);
  if (className) node.className = className;
  if (text !== undefined) node.textContent = text;
  return node;
}

/** The verdict word of a document, upper case as `magfit fit` prints it. */
const word = (d: FitDocument | null) => (d?.verdict ? d.verdict.toUpperCase() : 'NO ANSWER');

export class FileView {
  private views: CloudView[] = [];

  constructor(
    private verdict: HTMLElement,
    private cards: HTMLElement,
    private notes: HTMLElement,
    private text: HTMLElement,
    private download: (format: string, instance: number) => void,
  ) {}

  show(answer: Answered): void {
    const { view, readings } = answer;
    for (const v of this.views) v.dispose();
    this.views = [];
    this.cards.replaceChildren();
    const several = view.magnetometers.length > 1;
    this.cards.classList.toggle('several', several);
    this.verdict.replaceChildren(...this.summary(view.magnetometers, view.path));
    this.notes.textContent = view.notes.join(' · ');
    this.text.textContent = view.text;
    view.magnetometers.forEach((m, k) => this.cards.appendChild(this.card(m, readings[k], several)));
  }

  private summary(all: MagnetometerView[], path: string): Node[] {
    const words = all.map((m) => word(m.document));
    const overall = words.every((w) => w === 'ACCEPT') ? 'ACCEPT' : words.includes('REJECT') ? 'REJECT' : words[0];
    const big = el('span', `word ${overall.toLowerCase().replace(' ', '-')}`, overall);
    const nodes: Node[] = [big];
    if (all.length > 1) {
      nodes.push(el('span', 'each', ` ${all.length} magnetometers: ${all.map((m, k) => `${m.instance} ${words[k].toLowerCase()}`).join(', ')}`));
    } else {
      const d = all[0].document;
      const heading = all[0].heading_error;
      const error = typeof d?.predicted_error === 'number'
        ? `predicted error ${percent(d.predicted_error)}${heading ? ` (${heading})` : ''}`
        : heading ? `predicted heading error ${heading}` : '';
      nodes.push(el('span', 'each', ` ${error} · ${path} fit`));
    }
    return nodes;
  }

  private card(m: MagnetometerView, r: Readings, several: boolean): HTMLElement {
    const card = el('article', 'card');
    const d = m.document;
    const title = el('h2', undefined, several ? `Magnetometer ${m.instance}` : 'Calibration');
    title.appendChild(el('span', 'label', ` ${m.label}${typeof d?.samples === 'number' ? ` · ${d.samples} samples fitted` : ''}`));
    card.appendChild(title);
    if (!d) {
      card.appendChild(el('p', 'error', m.error ?? 'no answer'));
      return card;
    }
    const head = el('div', 'head');
    head.appendChild(el('span', `word ${word(d).toLowerCase()}`, word(d)));
    const figures = el('dl', 'figures');
    const figure = (name: string, value: string, what: string) => {
      const dt = el('dt', undefined, name);
      dt.title = what;
      figures.append(dt, el('dd', undefined, value));
    };
    if (typeof d.predicted_error === 'number') figure('predicted error', percent(d.predicted_error), 'the vector error predicted over every direction, not only the recorded ones: |calibrated − true| / field');
    if (m.heading_error) figure('heading error', m.heading_error, 'what that error means for a compass heading');
    if (typeof d.coverage === 'number') figure('coverage', `${Math.round(d.coverage * 100)} %`, "share of the sphere's directions holding a reading");
    if (typeof d.residual_rms === 'number') figure('residual', percent(d.residual_rms), 'RMS of |calibrated| / field − 1 over the samples fitted');
    if (d.outliers) figure('left out', `${d.outliers.count}`, 'samples the fit left out (spikes, disturbed stretches, …)');
    head.appendChild(figures);
    card.appendChild(head);

    const reasons = el('ul', 'reasons');
    for (const reason of d.reasons ?? []) reasons.appendChild(el('li', undefined, reason));
    card.appendChild(reasons);

    const missing = d.missing_directions ?? [];
    if (missing.length) {
      const list = el('ul', 'missing');
      for (const dir of missing) {
        const li = el('li');
        li.appendChild(el('strong', undefined, `missing (${dir.direction.map((v) => v.toFixed(2)).join(', ')}): `));
        li.append(dir.advice);
        list.appendChild(li);
      }
      card.appendChild(list);
    }
    if (d.deviation) card.appendChild(deviation(d.deviation));
    if (several) card.appendChild(this.buttons(m.instance));

    const views = el('div', 'views');
    const host = el('div');
    views.appendChild(host);
    const field = typeof d.field === 'number' && d.field > 0 ? d.field : 1;
    const view3d = new CloudView(host);
    view3d.set({ raw: r.raw, calibrated: r.calibrated, field, missing });
    this.views.push(view3d);
    const canvas = el('canvas', 'series');
    canvas.setAttribute('aria-label', '|B| over time');
    views.appendChild(canvas);
    card.appendChild(views);
    const leftOut = (d.outliers?.kinds ?? []).flatMap((k) => k.ranges);
    const calibrated = r.calibrated.length > 0;
    // Drawn once laid out (its size is the page's).
    requestAnimationFrame(() =>
      drawSeries(canvas, {
        xyz: calibrated ? r.calibrated : r.raw,
        field: calibrated ? field : 1,
        times: r.times,
        leftOut,
        label: calibrated ? '|calibrated| / field' : '|raw|',
      }),
    );
    const legend = el('p', 'legend', '3D: drag to turn, wheel or pinch to zoom; orange raw, blue calibrated (in units of the field), red caps the directions missing. |B|: blue the samples fitted, red those left out (disturbed stretches shaded).');
    card.appendChild(legend);
    return card;
  }

  private buttons(instance: number): HTMLElement {
    const bar = el('div', 'downloads small');
    const formats: [string, string][] = [
      ['json', `JSON (magnetometer ${instance})`],
      ['c', 'C header'],
      ['motioncal', 'MotionCal packet'],
      ['report', 'HTML report'],
    ];
    for (const [format, text] of formats) {
      const b = el('button', undefined, text);
      b.type = 'button';
      b.onclick = () => this.download(format, instance);
      bar.appendChild(b);
    }
    return bar;
  }
}

/** A vehicle's deviation card against its heading column: the curve, every 30°. */
function deviation(dev: NonNullable<FitDocument['deviation']>): HTMLElement {
  const box = el('div', 'deviation');
  const [a, b, c, d, e] = dev.coefficients_deg;
  box.appendChild(
    el('p', undefined,
      `Deviation against ${dev.column}: ${dev.residual_rms_deg.toFixed(2)}° RMS after the curve (${dev.before_rms_deg.toFixed(2)}° before, ${dev.pairs} pairs); ` +
      `δ(ψ) = ${a.toFixed(2)}° ${sign(b)} sin ψ ${sign(c)} cos ψ ${sign(d)} sin 2ψ ${sign(e)} cos 2ψ, added to the compass's heading ψ.`),
  );
  const table = el('table', 'card-table');
  const heads = el('tr'), values = el('tr');
  heads.appendChild(el('th', undefined, 'compass'));
  values.appendChild(el('th', undefined, 'deviation'));
  for (const [heading, delta] of dev.card) {
    heads.appendChild(el('td', undefined, `${heading.toFixed(0).padStart(3, '0')}°`));
    values.appendChild(el('td', undefined, `${delta >= 0 ? '+' : ''}${delta.toFixed(2)}°`));
  }
  table.append(heads, values);
  const scroll = el('div', 'card-scroll');
  scroll.appendChild(table);
  box.appendChild(scroll);
  return box;
}

const sign = (x: number) => `${x >= 0 ? '+' : '−'} ${Math.abs(x).toFixed(2)}°`;
