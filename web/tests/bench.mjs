// Benchmarks (measurements, not pass/fail): `magfit fit` of a 1 000 000-sample CSV in
// headless Chromium (the engine in its worker) against the native CLI on one thread and on
// every core; the whole page's time for the same file (read in pieces, analysed, drawn);
// the engine's memory; the .wasm's size raw and gzipped. Prints a Markdown table for
// docs/web.md.
import { gzipSync } from 'node:zlib';
import { readdirSync, readFileSync, statSync, writeFileSync } from 'node:fs';
import { cpus } from 'node:os';
import { join } from 'node:path';
import { artifacts, cli, choose, magfit, open, repo as repoRoot, web } from './browser.mjs';

const N = Number(process.env.BENCH_SAMPLES ?? 1_000_000);
const RUNS = Number(process.env.BENCH_RUNS ?? 3);
const csv = join(artifacts, `bench-${N}.csv`);
const sim = await magfit(['simulate', '-n', String(N), '--random-distortion', '--seed', '3', '-o', csv]);
if (sim.code !== 0) throw new Error(sim.stderr);
const mb = statSync(csv).size / 1e6;

const { execFileSync } = await import('node:child_process');
function native(threads) {
  const times = [];
  for (let k = 0; k < RUNS; k++) {
    const started = process.hrtime.bigint();
    execFileSync(cli, ['fit', csv, '--format', 'json'], { env: { ...process.env, RAYON_NUM_THREADS: String(threads) }, maxBuffer: 1 << 28 });
    times.push(Number(process.hrtime.bigint() - started) / 1e9);
  }
  return times;
}
const one = native(1);
const all = native(cpus().length);

const session = await open();
const { page } = session;
await page.goto(session.url);
const pageTimes = [];
for (let k = 0; k < RUNS; k++) {
  const started = Date.now();
  const state = await choose(page, csv);
  if (state !== 'answered') throw new Error(await page.getByRole('alert').textContent());
  pageTimes.push((Date.now() - started) / 1000);
}
const engineTimes = [];
let memory = 0;
for (let k = 0; k < RUNS; k++) {
  const timed = await page.evaluate(() => window.magfit.engine.request({ kind: 'json', options: {} }));
  engineTimes.push(timed.ms / 1000);
  memory = Math.max(memory, timed.memoryBytes);
}
const cliJson = JSON.parse((await magfit(['fit', csv, '--format', 'json'])).stdout);
const pageJson = JSON.parse(
  (await page.evaluate(() => window.magfit.engine.request({ kind: 'json', options: {} }))).json,
);
delete cliJson.source;
delete pageJson.source;
const same = JSON.stringify(cliJson) === JSON.stringify(pageJson);

// A large DataFlash log (BENCH_LOG_MB, default 200; 0 skips it), written by the example.
const logMb = Number(process.env.BENCH_LOG_MB ?? 200);
let logRows = '';
if (logMb > 0) {
  const writer = join(process.env.CARGO_TARGET_DIR ?? join(repoRoot, 'target'), 'release/examples/dataflash_log');
  const log = join(artifacts, `bench-${logMb}MB.bin`);
  execFileSync(writer, [log, String(logMb)]);
  const size = statSync(log).size / 1e6;
  const started = process.hrtime.bigint();
  // GNU time's -v gives the native peak memory (maximum resident set).
  const { spawnSync } = await import('node:child_process');
  const timedRun = spawnSync('/usr/bin/time', ['-v', cli, 'fit', log, '--format', 'json-lines'], {
    env: { ...process.env, RAYON_NUM_THREADS: '1' }, maxBuffer: 1 << 28,
  }).stderr;
  const nativeLog = Number(process.hrtime.bigint() - started) / 1e9;
  const nativeRss = (Number(/Maximum resident set size \(kbytes\): (\d+)/.exec(String(timedRun))?.[1] ?? NaN) / 1e3).toFixed(0);
  await page.reload();
  const t = Date.now();
  const state = await choose(page, log, 1_200_000);
  const pageLog = (Date.now() - t) / 1000;
  const said = state === 'answered' ? '' : ` (${await page.getByRole('alert').textContent()})`;
  // The engine's memory only grows: its size now is the peak of reading and analysing.
  const memoryLog = await page.evaluate(() => window.magfit.engine.request({ kind: 'memory' }));
  const fitMs = Number(await page.evaluate(() => document.body.dataset.fitMs));
  logRows = `| a DataFlash log, ${size.toFixed(0)} MB (2 compasses, MAG only: \`dataflash_log\` example) | native one thread ${nativeLog.toFixed(1)} s; the page ${pageLog.toFixed(1)} s${said} (the engine's analysis ${(fitMs / 1000).toFixed(1)} s of it); the engine's peak memory ${(memoryLog / 1e6).toFixed(0)} MB; native peak RSS ${nativeRss} MB |\n`;
}
await session.close();

const wasm = readdirSync(join(web, 'dist/assets')).find((f) => f.endsWith('.wasm'));
const bytes = readFileSync(join(web, 'dist/assets', wasm));
const gz = gzipSync(bytes, { level: 9 }).length;
const js = readdirSync(join(web, 'dist/assets')).filter((f) => f.endsWith('.js'));
const jsGz = js.reduce((s, f) => s + gzipSync(readFileSync(join(web, 'dist/assets', f)), { level: 9 }).length, 0);

const range = (t) => `${Math.min(...t).toFixed(2)}–${Math.max(...t).toFixed(2)} s`;
const table = `| measured (${RUNS} runs each, ${cpus().length} cores, ${new Date().toISOString().slice(0, 10)}) | |
|---|---|
| the CSV | ${N} samples, ${mb.toFixed(1)} MB (\`magfit simulate -n ${N} --random-distortion --seed 3\`) |
| native \`magfit fit --format json\`, one thread (\`RAYON_NUM_THREADS=1\`) | ${range(one)} |
| native, ${cpus().length} threads | ${range(all)} |
| Chromium, the engine's \`fit\` + JSON in its worker | ${range(engineTimes)} (${(Math.min(...engineTimes) / Math.min(...one)).toFixed(2)}× native on one thread) |
| Chromium, the page: read in pieces, analysed, shown | ${range(pageTimes)} |
| the engine's memory after it (WebAssembly memory) | ${(memory / 1e6).toFixed(0)} MB |
| the JSON of both | ${same ? 'the same (but for \`source\`, the file\'s path)' : 'DIFFERENT'} |
${logRows}| \`.wasm\` | ${(bytes.length / 1e6).toFixed(2)} MB raw, ${(gz / 1e3).toFixed(0)} KB gzip -9 |
| the page's JavaScript (three.js included) | ${(jsGz / 1e3).toFixed(0)} KB gzip -9 |
`;
console.log(table);
writeFileSync(join(artifacts, 'bench.md'), table);
