// The README's picture (docs/images/web-page.png): file mode at 900 px on a bundled recording.
// Run from web/ after `scripts/web build`: node tests/readme-shot.mjs
import { open, choose } from './browser.mjs';
const s = await open({ width: 900, height: 700 });
await s.page.goto(s.url);
await s.page.evaluate(() => (document.getElementById('options').open = false));
await choose(s.page, '../tests/data/real/hamagure_set1/data-set_1.csv');
await s.page.waitForTimeout(500);
const top = await s.page.locator('.summary').boundingBox();
await s.page.screenshot({ path: '../docs/images/web-page.png', fullPage: true, clip: { x: 0, y: top.y - 8, width: 900, height: 720 } });
await s.close();
