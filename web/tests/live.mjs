// Live mode in headless Chromium with a stand-in serial port (the standard Web Serial API,
// `navigator.serial`, injected before the page loads) that plays a simulated recording at
// its real rate: the page auto-stops where `magfit live --auto-stop` stops on the same
// stream, with the same calibration; it sends MotionCal's packet back; an unplugged cable
// keeps what was recorded; a wrong baud rate is said; a browser without Web Serial is told.
import { readFileSync, writeFileSync } from 'node:fs';
import { join } from 'node:path';
import { artifacts, check, done, download, magfit, open } from './browser.mjs';

const RATE = 50;
/** Offsets, matrix and field agree to this fraction of the field (the same stream, read alike). */
const TOLERANCE = 1e-9;

const sim = await magfit(['simulate', '--coverage', 'walk', '-n', '4000', '--random-distortion', '--seed', '7', '--stream', '--rate', '0']);
const stream = sim.stdout;
const streamFile = join(artifacts, 'walk.txt');
writeFileSync(streamFile, stream);
const calFile = join(artifacts, 'walk-cli.json');
const cli = await magfit(['live', streamFile, '--auto-stop', '-o', calFile, '--format', 'json-lines']);
check(cli.code === 0 || cli.code === 1, `magfit live --auto-stop ran (${cli.code})`);
const cliCal = JSON.parse(readFileSync(calFile, 'utf8'));
const cliStop = JSON.parse(cli.stdout.trim().split('\n').pop()).samples;

/** The stand-in port, in the page: lines at `rate` per second; `unplugAfter` lines, then gone. */
function standIn({ text, rate, unplugAfter, baud }) {
  const written = [];
  window.__written = written;
  const port = {
    readable: null,
    writable: new WritableStream({ write: (chunk) => void written.push(...chunk) }),
    async open({ baudRate }) {
      const lines = text.split('\n').filter((l) => l).map((l) => l + '\r\n');
      const encoder = new TextEncoder();
      let k = 0, timer = 0;
      const started = performance.now();
      this.readable = new ReadableStream({
        start(controller) {
          // Each tick sends every line due by now: the recording's real rate.
          timer = setInterval(() => {
            const due = Math.floor(((performance.now() - started) / 1000) * rate);
            while (k < Math.min(due, lines.length)) {
              if (unplugAfter !== undefined && k >= unplugAfter) {
                clearInterval(timer);
                controller.error(new DOMException('The device has been lost.', 'NetworkError'));
                return;
              }
              // At a wrong baud rate a board's bytes arrive as noise.
              const bytes = baudRate === baud ? encoder.encode(lines[k]) : Uint8Array.from(lines[k], (c) => (c.charCodeAt(0) * 37 + k) & 0xff);
              controller.enqueue(bytes);
              k++;
            }
            if (k >= lines.length) {
              clearInterval(timer);
              controller.close();
            }
          }, 20);
        },
        cancel() {
          clearInterval(timer);
        },
      });
    },
    async close() {},
  };
  Object.defineProperty(navigator, 'serial', { value: { requestPort: async () => port }, configurable: true });
}

async function livePage(plan, viewport) {
  const session = await open(viewport);
  if (plan) await session.context.addInitScript(standIn, plan);
  // A browser without Web Serial (Firefox, Safari, a phone).
  else await session.context.addInitScript(() => delete Navigator.prototype.serial);
  await session.page.goto(session.url + '#live');
  return session;
}

// 1. Auto-stop at the real rate, against the CLI.
{
  const s = await livePage({ text: stream, rate: RATE, baud: 115200 });
  const { page } = s;
  const started = Date.now();
  await page.getByRole('button', { name: /Connect/ }).click();
  await page.waitForTimeout(4000);
  await page.screenshot({ path: join(artifacts, 'live-filling-1280x800.png'), fullPage: true });
  const early = await page.locator('#live-stats').textContent();
  await page.waitForFunction(() => document.body.dataset.live === 'done', null, { timeout: 180_000 });
  const seconds = (Date.now() - started) / 1000;
  check(seconds > (cliStop / RATE) * 0.8, `played at the real rate: stopped after ${seconds.toFixed(1)} s (${cliStop} lines at ${RATE} Hz)`);
  check(/readings/.test(early), `the count grew on the way: ${early.slice(0, 80)}`);
  const got = await download(page, page.getByRole('button', { name: 'JSON', exact: true }));
  const cal = JSON.parse(got.body.toString('utf8'));
  const field = cliCal.field;
  const off = Math.max(...cal.offset.map((v, k) => Math.abs(v - cliCal.offset[k]))) / field;
  const mat = Math.max(...cal.matrix.flat().map((v, k) => Math.abs(v - cliCal.matrix.flat()[k])));
  check(cal.samples === cliCal.samples, `auto-stop kept the same samples as magfit live --auto-stop (${cal.samples}, ${cliCal.samples})`);
  check(off <= TOLERANCE && mat <= TOLERANCE && Math.abs(cal.field - field) / field <= TOLERANCE,
    `its calibration is magfit live --auto-stop's within ${TOLERANCE} of the field (offset ${off.toExponential(1)}, matrix ${mat.toExponential(1)})`);
  check(cal.verdict === cliCal.verdict, `the same verdict: ${cal.verdict}`);
  await page.getByRole('button', { name: /Send to the board/ }).click();
  await page.waitForFunction(() => window.__written.length >= 68);
  const packet = Buffer.from(await page.evaluate(() => window.__written));
  const offsetSent = [0, 1, 2].map((k) => packet.readFloatLE(26 + 4 * k));
  check(packet.length === 68 && offsetSent.every((v, k) => Math.abs(v - cliCal.offset[k]) < 1e-3 * field),
    `MotionCal's packet went back to the board, its offset the calibration's (${offsetSent.map((v) => v.toFixed(2))})`);
  await page.screenshot({ path: join(artifacts, 'live-1280x800.png'), fullPage: true });
  check(s.problems.length === 0, `no page errors${s.problems.length ? ': ' + s.problems.join('; ') : ''}`);
  await s.close();
}

// 2. Unplugged mid-stream: a message, and the recording kept.
{
  const unplugAfter = 300;
  const s = await livePage({ text: stream, rate: 200, unplugAfter, baud: 115200 }, { width: 390, height: 844 });
  const { page } = s;
  await page.getByRole('button', { name: /Connect/ }).click();
  await page.getByRole('alert').waitFor({ timeout: 60_000 });
  const message = await page.getByRole('alert').textContent();
  check(/gone/.test(message) && /kept/.test(message), `an unplug is said: ${message}`);
  const raw = await download(page, page.getByRole('button', { name: 'Raw stream', exact: true }));
  const played = stream.split('\n').slice(0, unplugAfter).map((l) => l + '\r\n').join('');
  const kept = raw.body.toString('utf8');
  const lines = kept.split('\r\n').length - 1;
  const readings = Number(/the (\d+) readings/.exec(message)?.[1]);
  // A port that goes drops what it had not handed over yet: what was read is kept, whole.
  check(kept.length > 0 && played.startsWith(kept) && lines === readings,
    `the raw stream as recorded is kept: ${raw.body.length} bytes, the first ${lines} lines played, the ${readings} readings said`);
  await page.screenshot({ path: join(artifacts, 'live-unplugged-390x844.png'), fullPage: true });
  await s.close();
}

// 3. A wrong baud rate: garbage lines, counted and said.
{
  const s = await livePage({ text: stream, rate: 200, baud: 115200 });
  const { page } = s;
  await page.locator('#baud').selectOption('9600');
  await page.getByRole('button', { name: /Connect/ }).click();
  await page.waitForFunction(() => /baud rate/.test(document.getElementById('live-stats').textContent), null, { timeout: 60_000 });
  check(true, `a wrong baud rate is said: ${(await page.locator('#live-stats').textContent()).slice(0, 120)}`);
  await page.getByRole('button', { name: 'Stop', exact: true }).click();
  await s.close();
}

// 4. No Web Serial: a clear message, the button off.
{
  const s = await livePage(null);
  const { page } = s;
  const said = await page.getByTestId('live-verdict').textContent();
  check(/no Web Serial/.test(said) && (await page.getByRole('button', { name: /Connect/ }).isDisabled()), `without Web Serial: ${said}`);
  await page.screenshot({ path: join(artifacts, 'live-no-serial-390x844.png') });
  await s.close();
}

done();
