// The live page (`skibot run --live`) in headless Chromium (Debian's `chromium`, driven by
// puppeteer-core): a short run held to the wall clock is started on a free port; the page must
// load without console errors or failed requests, get the scene and the run's frames as they
// are made, see the robot move down the slope and the run end, and draw both 3D views; the
// screenshot is kept and skibot must exit 0. Exit status 1 on any failure.
//
//     node tools/browser/live_test.mjs SKIBOT OUT_DIR SCREENSHOT.png
import { finish, open, serve } from './harness.mjs';

const [skibot, outDir, shot] = process.argv.slice(2);
if (!skibot || !outDir || !shot) {
  console.error('usage: node live_test.mjs SKIBOT OUT_DIR SCREENSHOT.png');
  process.exit(2);
}
const fail = (msg) => { console.error('live test: ' + msg); process.exitCode = 1; };
const seconds = 5;
const { proc: run, url, exited } = await serve(skibot, ['run', '--live', '--port', '0', '--realtime',
  '--no-figures', '--set', `sim.duration_s=${seconds}`, '--out', outDir]);
let browser;
try {
  const opened = await open(1280, 700);
  browser = opened.browser;
  const { page, errors } = opened;
  await page.goto(url, { waitUntil: 'load', timeout: 30000 });
  // the frames come as the run makes them, at the wall clock
  const early = await page.waitForFunction(() => {
    const g = window.skibotLive && window.skibotLive.received();
    return g && g.scene && g.frames >= 10 && !g.outcome && g;
  }, { timeout: 30000 }).then((h) => h.jsonValue())
    .catch(() => { fail('no frames arrived before the end of the run'); return null; });
  if (early) console.log(`scene and ${early.frames} frames while the run goes on (t = ${early.last[0].toFixed(2)} s)`);
  const got = await page.waitForFunction(() => {
    const g = window.skibotLive.received();
    return g.outcome && g;
  }, { timeout: 60000 }).then((h) => h.jsonValue());
  const moved = Math.hypot(got.last[1] - got.first[1], got.last[2] - got.first[2], got.last[3] - got.first[3]);
  console.log(`${got.frames} frames, t ${got.first[0].toFixed(2)} -> ${got.last[0].toFixed(2)} s, the robot moved ${moved.toFixed(2)} m, outcome ${got.outcome}`);
  if (!(got.frames >= 0.8 * 30 * seconds)) fail(`only ${got.frames} frames of about ${30 * seconds}`);
  if (!(moved > 5.0)) fail(`the robot moved ${moved} m in the run`);
  if (!(got.last[0] > seconds - 0.2)) fail(`the last frame is at ${got.last[0]} s of ${seconds}`);
  await finish(page, 'skibotLive', errors, shot, fail);
} finally {
  if (browser) await browser.close();
  const code = await Promise.race([exited, new Promise((r) => setTimeout(() => r('timeout'), 20000))]);
  if (code !== 0) {
    fail(`skibot run --live ended with ${code}`);
    run.kill();
  }
}
