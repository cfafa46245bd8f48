// File mode in headless Chromium against the page served on 127.0.0.1: for every bundled
// real recording the downloaded JSON is the CLI's (`magfit fit FILE --format json`,
// compared as parsed JSON; JSON lines for a file of several magnetometers), the CLI's
// error is the page's one-line alert, a bad file is named and the next one still works,
// the firmware outputs are the CLI's, and screenshots of each width are saved.
import { readdirSync, readFileSync, statSync, writeFileSync } from 'node:fs';
import { basename, dirname, join } from 'node:path';
import { artifacts, check, choose, done, download, magfit, open, repo, same } from './browser.mjs';

const DATA = /\.(csv|txt|bin|log|ulg|bag|mcap|jsonl?)$/i;
const real = join(repo, 'tests/data/real');
const files = readdirSync(real)
  .flatMap((d) => readdirSync(join(real, d)).map((f) => join(real, d, f)))
  .filter((f) => statSync(f).isFile() && DATA.test(f) && !/PROVENANCE|LICENSE/.test(basename(f)))
  .sort();

/** The CLI's answer, run where the file is so that it names the file as the page does. */
async function cliJson(file, extra = []) {
  const cwd = dirname(file), name = basename(file);
  const one = await magfit(['fit', name, '--format', 'json', ...extra], cwd);
  if (one.code !== 2) return { kind: 'document', values: [JSON.parse(one.stdout)] };
  const lines = await magfit(['fit', name, '--format', 'json-lines', ...extra], cwd);
  if (lines.code !== 2) return { kind: 'lines', values: lines.stdout.trim().split('\n').map((l) => JSON.parse(l)) };
  // Of several magnetometers, the error is the first one's that has no answer.
  const said = (one.stderr.includes('--instance N picks one') ? lines : one).stderr;
  return { kind: 'error', message: said.trim().split('\n').pop().replace(/^magfit: error: /, '') };
}

/** Numbers may differ by this relative amount (the platforms' libm), and nothing else. */
const ROUNDING = 1e-9;
let exact = 0, compared = 0;

/** Where two JSON values differ: [path, relative difference] (Infinity: not numbers). */
function differences(a, b, path = '') {
  if (typeof a === 'number' && typeof b === 'number') {
    const d = Math.abs(a - b) / Math.max(Math.abs(a), Math.abs(b), 1e-300);
    return a === b ? [] : [[path, d]];
  }
  if (Array.isArray(a) && Array.isArray(b) && a.length === b.length) return a.flatMap((v, k) => differences(v, b[k], `${path}[${k}]`));
  if (a && b && typeof a === 'object' && typeof b === 'object' && !Array.isArray(a) && !Array.isArray(b)) {
    const keys = new Set([...Object.keys(a), ...Object.keys(b)]);
    return [...keys].flatMap((k) => (k in a && k in b ? differences(a[k], b[k], `${path}.${k}`) : [[`${path}.${k}`, Infinity]]));
  }
  return JSON.stringify(a) === JSON.stringify(b) ? [] : [[path, Infinity]];
}

/** Change an option, and wait for the answer under it. */
async function changed(page, action) {
  await action();
  await page.locator('#options-form').dispatchEvent('change');
  // Each change analyses again; wait until the last one is shown.
  await page.waitForTimeout(100);
  await page.waitForFunction(() => document.body.dataset.state === 'answered', null, { timeout: 60_000 });
}

const jsonButton = (page) => page.getByRole('button', { name: 'JSON', exact: true });
const alertText = (page) => page.getByRole('alert').textContent();

const session = await open();
const { page } = session;
await page.goto(session.url);
check((await page.locator('#private').textContent()).includes('Nothing is uploaded'), 'the page says nothing is uploaded');

for (const file of files) {
  const name = file.slice(real.length + 1);
  const want = await cliJson(file);
  const state = await choose(page, file);
  if (want.kind === 'error') {
    const shown = state === 'error' ? await alertText(page) : '(an answer)';
    check(shown === want.message, `${name}: the CLI's error is the page's alert: ${shown}`);
    continue;
  }
  if (state !== 'answered') {
    check(false, `${name}: the page answers (it said: ${await alertText(page)})`);
    continue;
  }
  const got = await download(page, jsonButton(page));
  const text = got.body.toString('utf8');
  const values = want.kind === 'lines' ? text.trim().split('\n').map((l) => JSON.parse(l)) : [JSON.parse(text)];
  const count = values.length === want.values.length;
  const equal = count && values.every((v, k) => same(v, want.values[k]));
  // Else the numbers that differ, and by how much (the core takes its sine, cosine … from
  // libm on every platform, so that nothing should).
  const differ = count ? values.flatMap((v, k) => differences(v, want.values[k])) : [['(count)', Infinity]];
  check(equal, `${name}: the downloaded JSON (${got.name}) equals magfit fit's (${want.kind}, ${values.length})` +
    (equal ? '' : `, but for the last digits of ${differ.map(([p, d]) => `${p} (${d.toExponential(0)})`).join(', ')}`));
  if (!equal) writeFileSync(join(artifacts, `${basename(file)}.page.json`), text);
  exact += equal ? 1 : 0;
  compared++;
  const verdicts = await page.getByTestId('verdict').textContent();
  check(/^(ACCEPT|REJECT)/.test(verdicts), `${name}: the verdict is shown: ${verdicts.slice(0, 60)}`);
}

console.log(`     ${exact} of ${compared} documents with the same numbers as the CLI's`);

// A bad file: the library's own one-line message, then the next file still works.
const bad = join(artifacts, 'bad.csv');
writeFileSync(bad, 'x,y,z\n1,2,3\n4,oops,6\n');
const badCli = await cliJson(bad);
check((await choose(page, bad)) === 'error', 'a bad file gives an error');
const message = await alertText(page);
check(message === badCli.message && message.startsWith('bad.csv:3'), `the alert names the problem as the CLI does: ${message}`);
check(!message.includes('\n'), 'the message is one line');
await page.evaluate(() => (document.body.dataset.state = 'choosing'));
await page.locator('input[name="skip_bad_lines"]').check();
await page.waitForFunction(() => ['answered', 'error'].includes(document.body.dataset.state ?? ''));
const skipped = await cliJson(bad, ['--skip-bad-lines']);
check((await alertText(page)) === skipped.message, `Skip bad lines reads the file again as --skip-bad-lines: ${skipped.message}`);
await page.locator('input[name="skip_bad_lines"]').uncheck();
const good = join(real, 'hamagure_set1/data-set_1.csv');
check((await choose(page, good)) === 'answered', 'after a bad file, a good file is answered');
check(!(await page.getByRole('alert').isVisible()), 'and the alert is gone');
const goodJson = JSON.parse((await download(page, jsonButton(page))).body.toString('utf8'));
check(same(goodJson, (await cliJson(good)).values[0]), 'and its JSON is the CLI\'s');

// Options change the answer as the flags do, and the firmware outputs are the CLI's.
const magnet = join(real, 'broad_30_stationary_magnet_C/mag.csv');
await choose(page, magnet);
await changed(page, () => page.locator('#opt-units').selectOption('uT'));
for (const [label, format] of [['ArduPilot .param', 'ardupilot'], ['PX4 .params', 'px4'], ['C header', 'c']]) {
  const got = await download(page, page.getByRole('button', { name: label, exact: true }));
  const cli = await magfit(['fit', 'mag.csv', '--units', 'uT', '--format', format], dirname(magnet));
  check(got.body.toString('utf8') === cli.stdout, `${format} (--units uT) is the CLI's, byte for byte (${got.name})`);
}
const withUnits = JSON.parse((await download(page, jsonButton(page))).body.toString('utf8'));
const cliUnits = JSON.parse((await magfit(['fit', 'mag.csv', '--units', 'uT', '--format', 'json'], dirname(magnet))).stdout);
check(same(withUnits, cliUnits), 'the JSON under --units uT is the CLI\'s');
const packet = await download(page, page.getByRole('button', { name: 'MotionCal packet', exact: true }));
check(packet.body.length === 68 && packet.body[0] === 117 && packet.body[1] === 84, 'MotionCal\'s packet: 68 bytes, its signature');
const report = (await download(page, page.getByRole('button', { name: 'HTML report', exact: true }))).body.toString('utf8');
const cliReport = join(artifacts, 'mag-cli-report.html');
await magfit(['report', 'mag.csv', '--units', 'uT', '-o', cliReport], dirname(magnet));
const cliHtml = readFileSync(cliReport, 'utf8');
check(/^<!doctype html>/i.test(report) && report.includes('</html>'), `the HTML report (${report.length} bytes; the CLI's ${cliHtml.length}${report === cliHtml ? ', the same' : ''})`);
writeFileSync(join(artifacts, 'mag-page-report.html'), report);
await changed(page, () => page.locator('#opt-units').selectOption(''));

// The site's field, typed: as --lat --lon --date.
await changed(page, async () => {
  await page.locator('input[name="lat"]').fill('52.5');
  await page.locator('input[name="lon"]').fill('13.4');
  await page.locator('input[name="date"]').fill('2026-06-01');
});
const site = JSON.parse((await download(page, jsonButton(page))).body.toString('utf8'));
const cliSite = JSON.parse(
  (await magfit(['fit', 'mag.csv', '--lat', '52.5', '--lon', '13.4', '--date', '2026-06-01', '--format', 'json'], dirname(magnet))).stdout,
);
check(same(site, cliSite), 'with the site typed, the JSON is the CLI\'s with --lat --lon --date');
await changed(page, async () => {
  for (const n of ['lat', 'lon', 'date']) await page.locator(`input[name="${n}"]`).fill('');
});
await page.locator('input[name="date"]').blur();

// A vehicle's level turns (--vehicle), and a file dropped on the page instead of chosen.
const wheel = join(real, 'wagonwheel_example/data.csv');
await choose(page, wheel);
await changed(page, () => page.locator('input[name="vehicle"]').check());
const vehicle = JSON.parse((await download(page, jsonButton(page))).body.toString('utf8'));
const cliVehicle = JSON.parse((await magfit(['fit', 'data.csv', '--vehicle', '--format', 'json'], dirname(wheel))).stdout);
check(differences(vehicle, cliVehicle).every(([, d]) => d <= ROUNDING), 'with Vehicle ticked, the JSON is magfit fit --vehicle\'s');
await page.screenshot({ path: join(artifacts, 'file-vehicle-1280x800.png'), fullPage: true });
await changed(page, () => page.locator('input[name="vehicle"]').uncheck());

// A simulated drive with a GPS course: the deviation curve, as --heading-column gives it.
const drive = join(artifacts, 'drive.csv');
await magfit(['simulate', '--drive', '3', '--lat', '52.5', '--lon', '13.4', '--date', '2026-06-01', '--course-noise', '1', '-n', '2000', '-o', drive]);
await choose(page, drive);
await changed(page, async () => {
  await page.locator('input[name="lat"]').fill('52.5');
  await page.locator('input[name="lon"]').fill('13.4');
  await page.locator('input[name="date"]').fill('2026-06-01');
  await page.locator('input[name="heading_column"]').fill('gps_course_deg');
  await page.locator('input[name="heading_true"]').check();
});
const curve = JSON.parse((await download(page, jsonButton(page))).body.toString('utf8'));
const cliCurve = JSON.parse((await magfit(['fit', 'drive.csv', '--lat', '52.5', '--lon', '13.4', '--date', '2026-06-01',
  '--heading-column', 'gps_course_deg', '--heading-true', '--format', 'json'], artifacts)).stdout);
check(curve.deviation && differences(curve, cliCurve).every(([, d]) => d <= ROUNDING), 'the deviation curve is magfit fit --heading-column\'s');
check(await page.locator('.card-table').isVisible(), 'and its card is shown');
await page.screenshot({ path: join(artifacts, 'file-deviation-1280x800.png'), fullPage: true });
await changed(page, async () => {
  for (const n of ['lat', 'lon', 'date', 'heading_column']) await page.locator(`input[name="${n}"]`).fill('');
  await page.locator('input[name="heading_true"]').uncheck();
});
// A compass mounted upside down, level turns without an accelerometer: the page names the
// mounting that fixes it, and with it chosen the JSON is magfit fit --mount's.
const upsideFull = join(artifacts, 'upside-full.csv');
await magfit(['simulate', '--drive', '1.5', '--tilt', '0', '--random-distortion', '-n', '1500', '--seed', '5',
  '--misalignment', '180,0,0', '--lat', '52.51', '--lon', '13.33', '--date', '2025-06-01', '-o', upsideFull]);
const upside = join(artifacts, 'upside.csv');
writeFileSync(upside, readFileSync(upsideFull, 'utf8').trim().split('\n').map((l) => l.split(',').slice(0, 3).join(',')).join('\n') + '\n');
await choose(page, upside);
await changed(page, async () => {
  await page.locator('input[name="lat"]').fill('52.51');
  await page.locator('input[name="lon"]').fill('13.33');
  await page.locator('input[name="date"]').fill('2025-06-01');
});
const upsideText = await page.locator('[data-testid="verdict"]').textContent();
const mirrored = JSON.parse((await download(page, jsonButton(page))).body.toString('utf8'));
check(mirrored.verdict === 'reject' && mirrored.reasons.some((r) => r.includes('pass --mount ROLL_180')),
  `upside down without its mounting: rejected, the mounting named (${upsideText.slice(0, 40)})`);
await changed(page, () => page.locator('select[name="mount"]').selectOption('ROLL_180'));
const mounted = JSON.parse((await download(page, jsonButton(page))).body.toString('utf8'));
const cliMounted = JSON.parse((await magfit(['fit', 'upside.csv', '--lat', '52.51', '--lon', '13.33', '--date', '2025-06-01',
  '--mount', 'ROLL_180', '--format', 'json'], artifacts)).stdout);
check(mounted.verdict === 'accept' && mounted.planar.mount.name === 'ROLL_180' && same(mounted, cliMounted),
  'with Mounting ROLL_180, the JSON is magfit fit --mount ROLL_180\'s');
await changed(page, async () => {
  await page.locator('select[name="mount"]').selectOption('');
  for (const n of ['lat', 'lon', 'date']) await page.locator(`input[name="${n}"]`).fill('');
});

await page.evaluate(() => (document.body.dataset.state = 'choosing'));
const dropped = await page.evaluateHandle(
  ([name, text]) => {
    const transfer = new DataTransfer();
    transfer.items.add(new File([text], name));
    return transfer;
  },
  ['dropped.csv', readFileSync(good, 'utf8')],
);
await page.dispatchEvent('#drop', 'drop', { dataTransfer: dropped });
await page.waitForFunction(() => ['answered', 'error'].includes(document.body.dataset.state ?? ''));
const droppedJson = JSON.parse((await download(page, jsonButton(page))).body.toString('utf8'));
check(droppedJson.source === 'dropped.csv' && same({ ...droppedJson, source: '' }, { ...goodJson, source: '' }), 'a dropped file is answered as a chosen one');

// Screenshots of file mode: one magnetometer, several, an error; both widths.
async function shots(tag) {
  await choose(page, good);
  await page.waitForTimeout(400);
  await page.screenshot({ path: join(artifacts, `file-${tag}.png`), fullPage: true });
  await choose(page, join(real, 'px4_flight_review_ekf_failure/ekf_failure.ulg'));
  await page.waitForTimeout(400);
  await page.screenshot({ path: join(artifacts, `file-several-${tag}.png`), fullPage: true });
  await choose(page, bad);
  await page.screenshot({ path: join(artifacts, `file-error-${tag}.png`) });
}
await shots('1280x800');
await page.setViewportSize({ width: 390, height: 844 });
await shots('390x844');
const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
check(overflow <= 0, `at 390 px nothing is wider than the screen (${overflow} px over)`);

check(session.problems.length === 0, `no page errors and no request elsewhere${session.problems.length ? ': ' + session.problems.join('; ') : ''}`);

// Offline: once loaded, the page and its engine come from the service worker's cache.
await page.setViewportSize({ width: 1280, height: 800 });
await page.goto(session.url);
await page.evaluate(() => navigator.serviceWorker.ready);
await page.reload();
await session.context.setOffline(true);
await page.reload();
check((await choose(page, good)) === 'answered', 'offline after the first load, a file is still answered');
await session.context.setOffline(false);

await session.close();
done();
