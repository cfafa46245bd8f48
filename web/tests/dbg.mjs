import { open, choose, artifacts } from './browser.mjs';
const s = await open();
await s.page.goto(s.url);
for (let k = 0; k < 2; k++) {
  const t = Date.now();
  await choose(s.page, artifacts + '/bench-1000000.csv');
  const d = await s.page.evaluate(() => ({ ...document.body.dataset }));
  console.log('total', Date.now() - t, d.readMs, d.fitMs);
}
const t = Date.now();
const r = await s.page.evaluate(() => window.magfit.engine.request({ kind: 'json', options: {} }).then((x) => x.ms));
console.log('json', r, Date.now() - t);
await s.close();
