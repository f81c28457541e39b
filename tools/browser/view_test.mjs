// The 3D replay page in headless Chromium (Debian's `chromium`, driven by puppeteer-core):
// `skibot view RUN_DIR` is started on a free port, the page must load without console errors,
// the robot must move when the time slider moves, the camera pane must show a saved frame, and a
// screenshot is kept. Exit status 1 on any failure.
//
//     node tools/browser/view_test.mjs SKIBOT RUN_DIR SCREENSHOT.png
import { finish, open, serve } from './harness.mjs';

const [skibot, runDir, shot] = process.argv.slice(2);
if (!skibot || !runDir || !shot) {
  console.error('usage: node view_test.mjs SKIBOT RUN_DIR SCREENSHOT.png');
  process.exit(2);
}
const fail = (msg) => { console.error('view test: ' + msg); process.exitCode = 1; };
const t0 = Date.now();
const since = () => ((Date.now() - t0) / 1000).toFixed(1) + ' s';

const { proc: server, url } = await serve(skibot, ['view', runDir, '--port', '0']);
let browser;
try {
  const opened = await open(1280, 900);
  browser = opened.browser;
  const { page, errors, pending } = opened;
  await page.goto(url, { waitUntil: 'load', timeout: 30000 }).catch((e) => {
    throw new Error(`${e.message}; requests still open: ${[...pending].join(', ')}`);
  });
  await page.waitForFunction(() => window.skibotView && window.skibotView.ready(), { timeout: 60000 })
    .catch((e) => { throw new Error(`${e.message}; requests still open: ${[...pending].join(', ')}`); });
  console.log(`run loaded after ${since()}`);
  // pause, then the slider to two times: the robot must have moved down the slope between them
  await page.click('#play');
  const at = async (t) => page.evaluate((t) => {
    const s = document.getElementById('slider');
    s.value = String(t);
    s.dispatchEvent(new Event('input'));
    return window.skibotView.robotPosition();
  }, t);
  const a = await at(2.0);
  const b = await at(8.0);
  const moved = Math.hypot(b[0] - a[0], b[1] - a[1], b[2] - a[2]);
  console.log(`robot at 2 s ${a.map((v) => v.toFixed(2))}, at 8 s ${b.map((v) => v.toFixed(2))}: moved ${moved.toFixed(2)} m`);
  if (!(moved > 5.0)) fail(`the robot moved ${moved} m between 2 s and 8 s on the slider`);
  // the camera pane: a saved frame shown (the page picks the frame at the slider's time)
  await page.waitForFunction(() => {
    const c = document.getElementById('cam');
    return c.complete && c.naturalWidth > 0;
  }, { timeout: 30000 }).catch(() => fail('the camera pane shows no image'));
  const size = await page.evaluate(() => {
    const c = document.getElementById('cam');
    return [c.naturalWidth, c.naturalHeight];
  });
  console.log(`camera pane ${size[0]}x${size[1]}`);
  await finish(page, 'skibotView', errors, shot, fail);
} finally {
  if (browser) await browser.close();
  server.kill();
}
