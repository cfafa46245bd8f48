// The one typed boundary between the page and the worker that owns the engine.

/** The options of `magfit fit`, under the command line's names in snake_case. */
export interface FitOptions {
  model?: string;
  units?: string;
  field?: number;
  max_error?: number;
  instance?: number;
  lat?: number;
  lon?: number;
  alt?: number;
  date?: string;
  vehicle?: boolean;
  heading_column?: string;
  heading_true?: boolean;
  attitude?: boolean;
  no_attitude?: boolean;
  mount?: string;
  keep_outliers?: boolean;
  skip_bad_lines?: boolean;
}

export interface LiveOptions {
  line_format?: string;
  max_error?: number;
  field?: number;
}

/** A missing direction of the sphere, as the library's JSON has it. */
export interface MissingDirection {
  direction: [number, number, number];
  fraction: number;
  advice: string;
}

/** The library's JSON document of one magnetometer (the fields the page reads). */
export interface FitDocument {
  source?: string;
  samples?: number;
  model?: string;
  offset?: [number, number, number];
  matrix?: number[][];
  field?: number;
  residual_rms?: number;
  predicted_error?: number | null;
  predicted_heading_error_deg?: number | null;
  coverage?: number;
  verdict?: string;
  reasons?: string[];
  missing_directions?: MissingDirection[];
  outliers?: { count: number; kinds: { kind: string; ranges: [number, number][]; description: string }[] } | null;
  deviation?: {
    column: string;
    coefficients_deg: number[];
    residual_rms_deg: number;
    before_rms_deg: number;
    pairs: number;
    card: [number, number][];
  } | null;
  [key: string]: unknown;
}

export interface MagnetometerView {
  instance: number;
  label: string;
  path: string | null;
  document: FitDocument | null;
  error: string | null;
  heading_error: string | null;
  samples: number;
}

export interface View {
  source: string;
  path: string;
  json: string;
  text: string;
  notes: string[];
  position: [number, number, number] | null;
  time_column: string | null;
  magnetometers: MagnetometerView[];
}

/** One magnetometer's readings, `x, y, z` interleaved, and their times (maybe empty). */
export interface Readings {
  raw: Float32Array;
  calibrated: Float32Array;
  times: Float64Array;
}

/** What the live session shows (`magfit live --format json-lines`'s line). */
export interface LiveUpdate {
  samples: number;
  kept: number;
  bad_lines: number;
  rate_hz: number;
  verdict: string;
  predicted_error: number | null;
  coverage: number;
  residual_rms: number | null;
  progress: number;
  settled: boolean;
  next: string;
  reasons: string[];
  offset: [number, number, number] | null;
  matrix: number[][] | null;
  field: number | null;
}

export type Request =
  | { kind: 'open'; file: Blob; name: string; options: FitOptions }
  | { kind: 'analyse'; options: FitOptions }
  /** The JSON document alone, timed, and the engine's memory then (for the benchmarks). */
  | { kind: 'json'; options: FitOptions }
  /** The engine's memory, bytes (it only grows: its peak). */
  | { kind: 'memory' }
  | { kind: 'render'; format: string; instance: number }
  | { kind: 'motioncal'; instance: number }
  | { kind: 'report'; instance: number }
  | { kind: 'live-start'; options: LiveOptions; now: number }
  | { kind: 'live-lines'; lines: string[]; now: number; points: boolean }
  | { kind: 'live-json'; name: string }
  | { kind: 'live-motioncal' };

export interface Answered {
  view: View;
  readings: Readings[];
  /** Milliseconds the library's analysis took (the fit, without reading the file in). */
  fitMs: number;
  readMs: number;
}

export interface Timed {
  json: string;
  ms: number;
  memoryBytes: number;
}

export interface LiveState {
  update: LiveUpdate;
  done: boolean;
  firstBad: string | null;
  missing: MissingDirection[];
  raw?: Float32Array;
  calibrated?: Float32Array;
}

export type Reply =
  | { id: number; kind: 'progress'; phase: 'reading' | 'analysing'; done: number; total: number }
  | { id: number; kind: 'ok'; value: unknown }
  | { id: number; kind: 'error'; message: string; fatal: boolean };
