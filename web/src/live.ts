// Live mode: a board's serial lines read with the standard Web Serial API, fed to
// `magfit live`'s session in the worker. Everything that came is kept as it came (the
// raw stream), whatever ends the session: auto-stop, Stop, an unplugged cable.

import { CloudView } from './sphere';
import type { Engine } from './engine';
import { save } from './save';
import type { LiveOptions, LiveState } from './protocol';

// The part of Web Serial used here (not yet in TypeScript's DOM library).
interface SerialPortLike {
  open(options: { baudRate: number }): Promise<void>;
  close(): Promise<void>;
  readable: ReadableStream<Uint8Array> | null;
  writable: WritableStream<Uint8Array> | null;
}
interface SerialLike {
  requestPort(options?: object): Promise<SerialPortLike>;
}

/** Lines go to the engine in batches at most this often, ms. */
const BATCH_MS = 100;
/** The clouds are refreshed at most this often, ms. */
const POINTS_MS = 500;

const $ = <T extends HTMLElement = HTMLElement>(id: string) => document.getElementById(id) as T;
const now = () => performance.now() / 1000;

export class LiveMode {
  private port: SerialPortLike | null = null;
  private reader: ReadableStreamDefaultReader<Uint8Array> | null = null;
  private recorded: Uint8Array[] = [];
  private pending: string[] = [];
  private partial = '';
  private decoder = new TextDecoder();
  private sending = false;
  private lastPoints = 0;
  private state: LiveState | null = null;
  private errors: [number, number][] = [];
  private view: CloudView | null = null;
  private stopped = true;
  private started = 0;

  constructor(
    private engine: Engine,
    private showError: (message: string) => void,
    private clearError: () => void,
  ) {
    $('connect').addEventListener('click', () => void this.connect());
    $('stop').addEventListener('click', () => void this.stop('stopped'));
    $('download-raw').addEventListener('click', () => this.downloadRaw());
    $('download-live-json').addEventListener('click', () => void this.downloadJson());
    $('send-cal').addEventListener('click', () => void this.send());
  }

  private serial(): SerialLike | null {
    return (navigator as Navigator & { serial?: SerialLike }).serial ?? null;
  }

  /** The mode is shown: say at once when this browser cannot do it. */
  shown(): void {
    if (!this.view) this.view = new CloudView($('live-view'));
    if (!this.serial()) {
      $<HTMLButtonElement>('connect').disabled = true;
      $('live-verdict').textContent =
        'This browser has no Web Serial, so it cannot read a board: use Chrome or Edge on a desktop. File mode works here.';
    }
  }

  private async connect(): Promise<void> {
    const serial = this.serial();
    if (!serial) return this.shown();
    this.clearError();
    let port: SerialPortLike;
    try {
      port = await serial.requestPort();
    } catch (e) {
      // Closing the chooser is not an error worth a red line.
      $('live-verdict').textContent = `no port chosen (${e instanceof Error ? e.message : String(e)})`;
      return;
    }
    const baudRate = Number($<HTMLSelectElement>('baud').value);
    try {
      await port.open({ baudRate });
    } catch (e) {
      this.showError(`cannot open the port at ${baudRate} baud: ${e instanceof Error ? e.message : String(e)}`);
      return;
    }
    this.port = port;
    this.recorded = [];
    this.pending = [];
    this.partial = '';
    this.errors = [];
    this.decoder = new TextDecoder();
    this.started = now();
    const options: LiveOptions = { line_format: $<HTMLSelectElement>('line-format').value };
    this.state = await this.engine.request<LiveState>({ kind: 'live-start', options, now: now() });
    this.stopped = false;
    this.buttons();
    this.render();
    void this.read(port);
  }

  private async read(port: SerialPortLike): Promise<void> {
    if (!port.readable) {
      this.showError('the port gives nothing to read');
      return;
    }
    this.reader = port.readable.getReader();
    let gone: string | null = null;
    const timer = setInterval(() => void this.flush(), BATCH_MS);
    try {
      for (;;) {
        const { value, done } = await this.reader.read();
        if (done) break;
        if (!value || this.stopped) continue;
        this.recorded.push(value.slice());
        const text = this.partial + this.decoder.decode(value, { stream: true });
        const lines = text.split(/\r?\n|\r/);
        this.partial = lines.pop() ?? '';
        this.pending.push(...lines);
      }
    } catch (e) {
      // An unplugged cable: what was read is kept, and said once it is all in.
      if (!this.stopped) gone = e instanceof Error ? e.message : String(e);
    } finally {
      clearInterval(timer);
      this.reader?.releaseLock();
      this.reader = null;
      await this.flush(true);
      this.stopped = true;
      if (gone !== null) {
        this.port = null;
        const bytes = this.recorded.reduce((n, c) => n + c.length, 0);
        this.showError(
          `the board is gone (${gone}): the ${this.samples()} readings so far are kept (${bytes} bytes) — download the raw stream or the calibration`,
        );
      }
      this.buttons();
    }
  }

  private samples(): number {
    return this.state?.update.samples ?? 0;
  }

  private async flush(force = false): Promise<void> {
    if (this.sending || (!force && this.pending.length === 0) || !this.state) return;
    if (this.state.done && $<HTMLInputElement>('auto-stop').checked) return;
    this.sending = true;
    const lines = this.pending;
    this.pending = [];
    const points = force || performance.now() - this.lastPoints > POINTS_MS;
    try {
      const state = await this.engine.request<LiveState>({ kind: 'live-lines', lines, now: now(), points });
      if (points) this.lastPoints = performance.now();
      this.state = { ...state, raw: state.raw ?? this.state.raw, calibrated: state.calibrated ?? this.state.calibrated };
      if (state.update.predicted_error !== null) this.errors.push([now() - this.started, state.update.predicted_error]);
      this.render(points);
      if (state.done && $<HTMLInputElement>('auto-stop').checked && !this.stopped) {
        await this.stop('good enough: stopped by itself');
      }
    } catch (e) {
      this.showError(e instanceof Error ? e.message : String(e));
    } finally {
      this.sending = false;
    }
  }

  private async stop(why: string): Promise<void> {
    this.stopped = true;
    $('live-next').textContent = why;
    // The port stays open: the calibration can still be sent back.
    await this.reader?.cancel().catch(() => undefined);
    this.buttons();
  }

  private buttons(): void {
    const reading = !this.stopped;
    $<HTMLButtonElement>('connect').disabled = reading || !this.serial();
    $<HTMLButtonElement>('stop').disabled = !reading;
    $<HTMLButtonElement>('download-raw').disabled = this.recorded.length === 0;
    const calibrated = this.state?.update.offset != null;
    $<HTMLButtonElement>('download-live-json').disabled = !calibrated;
    $<HTMLButtonElement>('send-cal').disabled = !calibrated || !this.port || reading;
    document.body.dataset.live = reading ? 'reading' : this.state?.done ? 'done' : 'stopped';
  }

  private render(points = true): void {
    const s = this.state;
    if (!s) return;
    const u = s.update;
    const verdict = $('live-verdict');
    verdict.textContent = `${u.verdict.toUpperCase()}${u.settled ? ' — settled, good enough to stop' : ' (not yet settled)'}`;
    verdict.className = `verdict ${u.settled ? 'accept' : 'reject'}`;
    if (!this.stopped) $('live-next').textContent = u.next;
    const pe = u.predicted_error === null ? '—' : `${(u.predicted_error * 100).toFixed(2)} %`;
    let stats = `${u.samples} readings (${u.kept} kept) · ${u.rate_hz.toFixed(0)} Hz · predicted error ${pe} · coverage ${Math.round(u.coverage * 100)} %`;
    if (u.bad_lines > 0) {
      stats += ` · ${u.bad_lines} lines were not readings (first: ${s.firstBad ?? '?'})`;
      // Mostly garbage: the usual cause is the baud rate.
      if (u.bad_lines > 20 && u.bad_lines > u.samples) stats += ` — is the baud rate right (now ${$<HTMLSelectElement>('baud').value})?`;
    }
    $('live-stats').textContent = stats;
    $<HTMLProgressElement>('live-progress').value = u.progress;
    if (points && this.view && s.raw) {
      this.view.set({ raw: s.raw, calibrated: s.calibrated ?? new Float32Array(), field: u.field ?? fieldOf(s.raw), missing: s.missing });
    }
    this.drawErrors();
    this.buttons();
  }

  private drawErrors(): void {
    const canvas = $<HTMLCanvasElement>('live-error');
    const g = canvas.getContext('2d');
    if (!g) return;
    const w = (canvas.width = canvas.clientWidth || 600), h = (canvas.height = canvas.clientHeight || 200);
    g.clearRect(0, 0, w, h);
    g.fillStyle = '#333';
    g.font = '12px system-ui, sans-serif';
    g.fillText('predicted error, % (log scale) — falls as the sphere fills', 8, 14);
    if (this.errors.length < 2) return;
    const t1 = this.errors[this.errors.length - 1][0] || 1;
    const logs = this.errors.map(([, e]) => Math.log10(Math.max(1e-4, e * 100)));
    const lo = Math.min(-1, ...logs), hi = Math.max(1, ...logs);
    const x = (t: number) => 48 + (t / t1) * (w - 58);
    const y = (l: number) => 22 + (1 - (l - lo) / (hi - lo)) * (h - 40);
    g.strokeStyle = '#bbb';
    for (const l of [-1, 0, 1, 2].filter((l) => l >= lo && l <= hi)) {
      g.beginPath();
      g.moveTo(48, y(l));
      g.lineTo(w - 10, y(l));
      g.stroke();
      g.fillText(`${10 ** l} %`, 4, y(l) + 4);
    }
    g.strokeStyle = '#2060d0';
    g.lineWidth = 2;
    g.beginPath();
    this.errors.forEach(([t], k) => (k ? g.lineTo(x(t), y(logs[k])) : g.moveTo(x(t), y(logs[k]))));
    g.stroke();
    g.fillText(`${t1.toFixed(0)} s`, w - 40, h - 4);
  }

  private downloadRaw(): void {
    save('magfit-live-raw.txt', this.recorded as BlobPart[], 'text/plain');
  }

  private async downloadJson(): Promise<void> {
    try {
      const json = await this.engine.request<string>({ kind: 'live-json', name: 'serial port' });
      save('magfit-live.json', [json], 'application/json');
    } catch (e) {
      this.showError(e instanceof Error ? e.message : String(e));
    }
  }

  /** MotionCal's packet, written to the port as `magfit live --send motioncal` does. */
  private async send(): Promise<void> {
    if (!this.port?.writable) return this.showError('the port cannot be written to');
    try {
      const packet = await this.engine.request<Uint8Array>({ kind: 'live-motioncal' });
      const writer = this.port.writable.getWriter();
      await writer.write(packet);
      writer.releaseLock();
      $('live-next').textContent = 'sent the calibration to the board (MotionCal packet)';
    } catch (e) {
      this.showError(`cannot send the calibration: ${e instanceof Error ? e.message : String(e)}`);
    }
  }
}

/** Before the first fit: the clouds scaled by the readings' mean size. */
function fieldOf(xyz: Float32Array): number {
  let sum = 0;
  const n = xyz.length / 3;
  for (let i = 0; i < n; i++) sum += Math.hypot(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
  return n ? sum / n : 1;
}

