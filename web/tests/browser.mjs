// What the browser tests share: the page served on 127.0.0.1, headless Chromium driven by
// playwright-core with a fresh profile, the CLI the page is compared with, screenshots.
import { chromium } from 'playwright-core';
import { execFile } from 'node:child_process';
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { serve } from '../scripts/serve.mjs';

export const web = resolve(dirname(fileURLToPath(import.meta.url)), '..');
export const repo = resolve(web, '..');
export const artifacts = join(web, 'test-artifacts');
mkdirSync(artifacts, { recursive: true });

export const cli = process.env.MAGFIT_CLI ?? join(repo, 'target/release/magfit');

/** Run the CLI in `cwd`: its exit code, standard output and standard error. */
export function magfit(args, cwd = repo, input) {
  return new Promise((ok) => {
    const child = execFile(cli, args, { cwd, maxBuffer: 1 << 30 }, (error, stdout, stderr) =>
      ok({ code: error ? (error.code ?? 1) : 0, stdout, stderr }),
    );
    if (input !== undefined) child.stdin.end(input);
  });
}

/** The page served from web/dist and a browser on it; `close()` ends both. */
export async function open({ width = 1280, height = 800 } = {}) {
  const server = await serve(join(web, 'dist'));
  const url = `http://127.0.0.1:${server.address().port}/`;
  const profile = mkdtempSync(join(tmpdir(), 'magfit-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
    headless: true,
    acceptDownloads: true,
    viewport: { width, height },
    args: [
      '--no-sandbox',
      '--disable-gpu',
      '--disable-background-networking',
      '--disable-component-update',
      '--disable-sync',
      // WebGL without a GPU, for the 3D views.
      '--use-angle=swiftshader',
      '--enable-unsafe-swiftshader',
    ],
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const problems = [];
  page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
  page.on('console', (m) => {
    if (m.type() === 'error') problems.push(`console: ${m.text()}`);
  });
  // Nothing may leave the machine: every request must be to the page's own server.
  page.on('request', (r) => {
    const u = r.url();
    if (!u.startsWith(url) && !u.startsWith('blob:') && !u.startsWith('data:')) problems.push(`request elsewhere: ${u}`);
  });
  return {
    url,
    page,
    context,
    problems,
    async close() {
      await context.close();
      server.close();
      rmSync(profile, { recursive: true, force: true });
    },
  };
}

/** Choose `file` in the page's file input and wait for its answer or its error. */
export async function choose(page, file, timeout = 120_000) {
  await page.evaluate(() => (document.body.dataset.state = 'choosing'));
  await page.locator('input[type="file"]').setInputFiles(file);
  await page.waitForFunction(() => ['answered', 'error'].includes(document.body.dataset.state ?? ''), null, { timeout });
  return page.evaluate(() => document.body.dataset.state);
}

/** Click the button and read what it downloads. */
export async function download(page, button) {
  const [got] = await Promise.all([page.waitForEvent('download'), button.click()]);
  const path = await got.path();
  const { readFile } = await import('node:fs/promises');
  return { name: got.suggestedFilename(), body: await readFile(path) };
}

let failures = 0;
export function check(ok, what) {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) failures++;
}
export function done() {
  console.log(failures ? `${failures} failed` : 'all passed');
  process.exitCode = failures ? 1 : 0;
}

/** Deep equality of parsed JSON values. */
export function same(a, b) {
  return JSON.stringify(sorted(a)) === JSON.stringify(sorted(b));
}
function sorted(v) {
  if (Array.isArray(v)) return v.map(sorted);
  if (v && typeof v === 'object') return Object.fromEntries(Object.keys(v).sort().map((k) => [k, sorted(v[k])]));
  return v;
}
