// The page: file mode and live mode over one engine in a worker.

import './style.css';
import { Engine } from './engine';
import { FileView } from './fileview';
import { LiveMode } from './live';
import { save } from './save';
import type { Answered, FitOptions } from './protocol';

const $ = <T extends HTMLElement = HTMLElement>(id: string) => document.getElementById(id) as T;

const engine = new Engine();

declare global {
  interface Window {
    /** The engine, for the benchmarks and outside checks. */
    magfit?: { engine: Engine };
  }
}
window.magfit = { engine };
const alertBox = $('alert');
const progress = $('progress');
const progressBar = $<HTMLProgressElement>('progress-bar');
const progressText = $('progress-text');
const form = $<HTMLFormElement>('options-form');
const answerSection = $('answer');

/** One line, the library's own message. */
export function showError(message: string): void {
  alertBox.textContent = message.split('\n')[0];
  alertBox.hidden = false;
}

function clearError(): void {
  alertBox.hidden = true;
  alertBox.textContent = '';
}

let current: { name: string; answer: Answered } | null = null;
/** The last file chosen, answered or not: a changed option (Skip bad lines) reads it again. */
let lastFile: File | null = null;

/** Counts the requests whose answers are shown: only the latest one's is. */
let again = 0;

const view = new FileView($('verdict'), $('magnetometers'), $('notes'), $('text'), (format, instance) =>
  void download(format, instance),
);

engine.info.then((info) => {
  $('version').textContent = `magfit ${info.version}`;
  const select = $<HTMLSelectElement>('opt-model');
  for (const [name, what] of info.models) {
    const option = new Option(name, name, name === 'ellipsoid', name === 'ellipsoid');
    option.title = what;
    select.appendChild(option);
  }
});

/** The form as the library's options (only what is set: the rest is the library's default). */
function options(): FitOptions {
  const data = new FormData(form);
  const text = (name: string) => String(data.get(name) ?? '').trim();
  const number = (name: string) => (text(name) === '' ? undefined : Number(text(name)));
  const o: FitOptions = {};
  if (text('model')) o.model = text('model');
  if (text('units')) o.units = text('units');
  if (number('field') !== undefined) o.field = number('field');
  const maxError = number('max_error');
  if (maxError !== undefined && maxError > 0) o.max_error = maxError / 100;
  if (number('instance') !== undefined) o.instance = number('instance');
  const lat = number('lat'), lon = number('lon');
  if (lat !== undefined && lon !== undefined) {
    o.lat = lat;
    o.lon = lon;
    if (number('alt') !== undefined) o.alt = number('alt');
    // The date is always given: the engine has no clock of its own.
    o.date = text('date') || new Date().toISOString().slice(0, 10);
  }
  if (data.get('vehicle')) o.vehicle = true;
  if (text('mount')) o.mount = text('mount');
  if (text('heading_column')) o.heading_column = text('heading_column');
  if (data.get('heading_true')) o.heading_true = true;
  const attitude = text('attitude_path');
  if (attitude === 'always') o.attitude = true;
  if (attitude === 'never') o.no_attitude = true;
  if (data.get('keep_outliers')) o.keep_outliers = true;
  if (data.get('skip_bad_lines')) o.skip_bad_lines = true;
  return o;
}

function setProgress(phase: string, done: number, total: number): void {
  progress.hidden = false;
  if (phase === 'reading') {
    progressBar.value = total ? done / total : 1;
    progressText.textContent = `reading ${(done / 1e6).toFixed(1)} of ${(total / 1e6).toFixed(1)} MB`;
  } else {
    progressBar.removeAttribute('value');
    progressText.textContent = 'analysing…';
  }
}

function shown(name: string, answer: Answered): void {
  current = { name, answer };
  progress.hidden = true;
  document.body.dataset.readMs = answer.readMs.toFixed(0);
  document.body.dataset.fitMs = answer.fitMs.toFixed(0);
  clearError();
  answerSection.hidden = false;
  view.show(answer);
  const several = answer.view.magnetometers.length > 1 || answer.view.path === 'several';
  // With several magnetometers the single-calibration outputs are per magnetometer.
  for (const b of document.querySelectorAll<HTMLButtonElement>('#downloads button')) {
    b.hidden = several && ['c', 'motioncal', 'report'].includes(b.dataset.format ?? '');
  }
  const instance = $<HTMLSelectElement>('opt-instance');
  if (several && instance.options.length <= 1) {
    for (const m of answer.view.magnetometers) instance.appendChild(new Option(`${m.instance}: ${m.label}`, String(m.instance)));
  }
  const logPosition = $<HTMLButtonElement>('use-log-position');
  logPosition.hidden = !answer.view.position;
  document.body.dataset.state = 'answered';
}

function failed(e: unknown): void {
  progress.hidden = true;
  $('use-log-position').hidden = true;
  answerSection.hidden = true;
  showError(e instanceof Error ? e.message : String(e));
  document.body.dataset.state = 'error';
}

async function openFile(file: File): Promise<void> {
  lastFile = file;
  document.body.dataset.state = 'busy';
  // A new file: an analysis of the last one still under way is not shown.
  const mine = ++again;
  // A new file: its own magnetometers, the previous file's choice forgotten.
  const instance = $<HTMLSelectElement>('opt-instance');
  instance.replaceChildren(new Option('each', ''));
  setProgress('reading', 0, file.size);
  try {
    const answer = await engine.request<Answered>(
      { kind: 'open', file, name: file.name, options: options() },
      (p) => setProgress(p.phase, p.done, p.total),
    );
    if (mine === again) shown(file.name, answer);
  } catch (e) {
    current = null;
    if (mine === again) failed(e);
  }
}
async function analyseAgain(): Promise<void> {
  if (!current) {
    if (lastFile) await openFile(lastFile);
    return;
  }
  const mine = ++again;
  document.body.dataset.state = 'busy';
  setProgress('analysing', 0, 1);
  try {
    const answer = await engine.request<Answered>({ kind: 'analyse', options: options() });
    if (mine === again) shown(current.name, answer);
  } catch (e) {
    if (mine === again) failed(e);
  }
}

const extension: Record<string, string> = {
  json: '.json',
  ardupilot: '.param',
  px4: '.params',
  c: '.h',
  motioncal: '-motioncal.bin',
  report: '.html',
  text: '.txt',
};


async function download(format: string, instance: number): Promise<void> {
  if (!current) return;
  const base = current.name.replace(/\.[^.]*$/, '') + (instance >= 0 ? `-mag${instance}` : '');
  try {
    clearError();
    if (format === 'json' && instance < 0) {
      // The document `magfit fit --format json` prints (JSON lines for several magnetometers).
      const several = current.answer.view.path === 'several';
      save(base + (several ? '.jsonl' : '.json'), [current.answer.view.json], 'application/json');
    } else if (format === 'motioncal') {
      const packet = await engine.request<Uint8Array>({ kind: 'motioncal', instance });
      save(base + extension.motioncal, [packet as Uint8Array<ArrayBuffer>], 'application/octet-stream');
    } else if (format === 'report') {
      const html = await engine.request<string>({ kind: 'report', instance });
      save(base + extension.report, [html], 'text/html');
    } else {
      const body = await engine.request<string>({ kind: 'render', format, instance });
      save(base + extension[format], [body], format === 'json' ? 'application/json' : 'text/plain');
    }
  } catch (e) {
    showError(e instanceof Error ? e.message : String(e));
  }
}

// File input and drop.
const input = $<HTMLInputElement>('file-input');
input.addEventListener('change', () => {
  const file = input.files?.[0];
  if (file) void openFile(file);
  // The same file chosen again is a new choice.
  input.value = '';
});
const drop = $('drop');
for (const type of ['dragenter', 'dragover']) {
  drop.addEventListener(type, (e) => {
    e.preventDefault();
    drop.classList.add('over');
  });
}
drop.addEventListener('dragleave', () => drop.classList.remove('over'));
drop.addEventListener('drop', (e) => {
  e.preventDefault();
  drop.classList.remove('over');
  const file = e.dataTransfer?.files[0];
  if (file) void openFile(file);
});
// A file dropped anywhere else is not opened by the browser as a page.
window.addEventListener('dragover', (e) => e.preventDefault());
window.addEventListener('drop', (e) => e.preventDefault());

for (const b of document.querySelectorAll<HTMLButtonElement>('#downloads button')) {
  b.addEventListener('click', () => void download(b.dataset.format ?? 'json', -1));
}

form.addEventListener('change', () => void analyseAgain());
form.addEventListener('submit', (e) => e.preventDefault());

$('use-log-position').addEventListener('click', () => {
  const p = current?.answer.view.position;
  if (!p) return;
  setSite(p[0], p[1], p[2]);
});
$('use-my-location').addEventListener('click', () => {
  if (!('geolocation' in navigator)) {
    showError('this browser gives no location: type the latitude and longitude');
    return;
  }
  navigator.geolocation.getCurrentPosition(
    (pos) => setSite(pos.coords.latitude, pos.coords.longitude, pos.coords.altitude ?? undefined),
    (e) => showError(`no location from the browser (${e.message}): type the latitude and longitude`),
  );
});

function setSite(lat: number, lon: number, alt?: number): void {
  const field = (name: string) => form.elements.namedItem(name) as HTMLInputElement;
  field('lat').value = lat.toFixed(5);
  field('lon').value = lon.toFixed(5);
  if (alt !== undefined && Number.isFinite(alt)) field('alt').value = alt.toFixed(0);
  void analyseAgain();
}

// Modes.
const live = new LiveMode(engine, showError, clearError);
function mode(name: 'file' | 'live'): void {
  $('file-mode').hidden = name !== 'file';
  $('live-mode').hidden = name !== 'live';
  $('tab-file').setAttribute('aria-selected', String(name === 'file'));
  $('tab-live').setAttribute('aria-selected', String(name === 'live'));
  if (name === 'live') live.shown();
}
$('tab-file').addEventListener('click', () => mode('file'));
$('tab-live').addEventListener('click', () => mode('live'));
if (location.hash === '#live') mode('live');

// Offline after the first load; not where service workers are unavailable (file://).
if ('serviceWorker' in navigator && location.protocol !== 'file:' && import.meta.env.PROD) {
  navigator.serviceWorker.register('./sw.js').catch(() => undefined);
}
