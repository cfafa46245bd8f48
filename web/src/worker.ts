// The worker owns the engine (magfit compiled to WebAssembly): the page never waits on it.
// Files are read here in pieces straight into the engine's memory, so a large log costs
// its size once and the page stays responsive while it is read and analysed.

import init, { Live, Recording, lastPanic, models, version } from './pkg/magfit_wasm.js';
import { standInForTextLayout } from './report-fonts';
import type { Answered, LiveState, Timed, LiveUpdate, MissingDirection, Readings, Reply, Request, View } from './protocol';

/** Bytes read per piece: small enough for a steady progress bar, large enough to be quick. */
const PIECE = 8 * 1024 * 1024;

standInForTextLayout();
const ready = init();
let recording: Recording | null = null;
let live: Live | null = null;

const post = (reply: Reply, transfer: Transferable[] = []) =>
  (self as unknown as Worker).postMessage(reply, transfer);

async function open(id: number, file: Blob, name: string): Promise<void> {
  recording?.free();
  recording = null;
  const next = new Recording(name, file.size);
  for (let at = 0; at < file.size; at += PIECE) {
    const piece = new Uint8Array(await file.slice(at, Math.min(file.size, at + PIECE)).arrayBuffer());
    next.push(piece);
    post({ id, kind: 'progress', phase: 'reading', done: Math.min(file.size, at + PIECE), total: file.size });
  }
  recording = next;
}

function analyse(id: number, options: object, readMs: number): [Answered, Transferable[]] {
  if (!recording) throw new Error('no file yet');
  post({ id, kind: 'progress', phase: 'analysing', done: 0, total: 1 });
  const started = performance.now();
  const view = JSON.parse(recording.analyse(JSON.stringify(options))) as View;
  const fitMs = performance.now() - started;
  const readings: Readings[] = view.magnetometers.map((_, k) => ({
    raw: recording!.raw(k),
    calibrated: recording!.calibrated(k),
    times: recording!.times(k),
  }));
  const transfer = readings.flatMap((r) => [r.raw.buffer, r.calibrated.buffer, r.times.buffer]);
  return [{ view, readings, fitMs, readMs }, transfer];
}

function liveState(points: boolean, now: number): [LiveState, Transferable[]] {
  if (!live) throw new Error('not connected');
  const state: LiveState = {
    update: JSON.parse(live.update(now)) as LiveUpdate,
    done: live.done(),
    firstBad: live.firstBad() ?? null,
    missing: JSON.parse(live.missing()) as MissingDirection[],
  };
  if (!points) return [state, []];
  const raw = live.raw();
  const calibrated = live.calibrated();
  return [{ ...state, raw, calibrated }, [raw.buffer, calibrated.buffer]];
}

async function handle(id: number, request: Request): Promise<[unknown, Transferable[]]> {
  await ready;
  switch (request.kind) {
    case 'open': {
      const started = performance.now();
      await open(id, request.file, request.name);
      return analyse(id, request.options, performance.now() - started);
    }
    case 'analyse':
      return analyse(id, request.options, 0);
    case 'json': {
      const started = performance.now();
      const json = need(recording).json(JSON.stringify(request.options));
      const timed: Timed = { json, ms: performance.now() - started, memoryBytes: (await ready).memory.buffer.byteLength };
      return [timed, []];
    }
    case 'memory':
      return [(await ready).memory.buffer.byteLength, []];
    case 'render':
      return [need(recording).render(request.format, request.instance), []];
    case 'motioncal': {
      const packet = need(recording).motioncal(request.instance);
      return [packet, [packet.buffer]];
    }
    case 'report':
      return [need(recording).report(request.instance), []];
    case 'live-start':
      live?.free();
      live = new Live(JSON.stringify(request.options), request.now);
      return liveState(true, request.now);
    case 'live-lines': {
      const session = need(live);
      for (const line of request.lines) {
        session.line(line);
        // As `magfit live --auto-stop`: nothing after the line that settled it.
        if (session.done()) break;
      }
      return liveState(request.points, request.now);
    }
    case 'live-json':
      return [need(live).calibrationJson(request.name), []];
    case 'live-motioncal': {
      const packet = need(live).motioncal();
      return [packet, [packet.buffer]];
    }
  }
}

function need<T>(value: T | null): T {
  if (value === null) throw new Error('no file yet: choose one first');
  return value;
}

// One request at a time, in order: a file being read in pieces is never analysed half-read.
let queue: Promise<unknown> = Promise.resolve();

self.onmessage = (event: MessageEvent<{ id: number; request: Request }>) => {
  const { id, request } = event.data;
  queue = queue.then(() => run(id, request));
};

function run(id: number, request: Request): Promise<void> {
  return handle(id, request).then(
    ([value, transfer]) => post({ id, kind: 'ok', value }, transfer),
    (e: unknown) => {
      // A panic leaves the engine unusable: the page starts a new worker.
      const panic = e instanceof WebAssembly.RuntimeError ? lastPanic() : undefined;
      const message = panic ? `internal error: ${panic}` : e instanceof Error ? e.message : String(e);
      post({ id, kind: 'error', message, fatal: panic !== undefined || e instanceof WebAssembly.RuntimeError });
    },
  );
}

// The page asks for these once, at start.
ready.then(() => post({ id: 0, kind: 'ok', value: { version: version(), models: JSON.parse(models()) } }));
