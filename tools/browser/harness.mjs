// What the browser tests share: skibot started with the address it prints, headless Chromium
// (Debian's `chromium`, SwiftShader WebGL) and a page that collects its errors.
import { spawn } from 'node:child_process';
import puppeteer from 'puppeteer-core';

// Starts `skibot ARGS...` and waits (30 s at most) for the http://127.0.0.1:PORT/ it prints;
// returns the process, the address, and a promise of its exit code.
export async function serve(skibot, args) {
  const proc = spawn(skibot, args, { stdio: ['ignore', 'pipe', 'inherit'] });
  const exited = new Promise((resolve) => proc.on('exit', (c) => resolve(c)));
  const url = await new Promise((resolve, reject) => {
    let text = '';
    const what = `skibot ${args[0]}`;
    const timer = setTimeout(() => reject(new Error(`no address printed by ${what}`)), 30000);
    proc.stdout.on('data', (d) => {
      text += d;
      const m = text.match(/http:\/\/127\.0\.0\.1:\d+\/?/);
      if (m) {
        clearTimeout(timer);
        resolve(m[0]);
      }
    });
    proc.on('exit', (c) => reject(new Error(`${what} exited with ${c}`)));
  });
  return { proc, url, exited };
}

// Headless Chromium with WebGL, and a new page of `width` x `height` whose console errors,
// page errors, failed requests and HTTP errors are gathered in `errors`; the requests still
// open are in `pending`.
export async function open(width, height) {
  const browser = await puppeteer.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    args: ['--no-sandbox', '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
      `--window-size=${width},${height}`],
  });
  let page;
  try {
    page = await browser.newPage();
    await page.setViewport({ width, height });
  } catch (e) {
    await browser.close();
    throw e;
  }
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('requestfailed', (r) => errors.push('request failed: ' + r.url()));
  page.on('response', (r) => { if (r.status() >= 400) errors.push(`${r.status()} for ${r.url()}`); });
  const pending = new Set();
  page.on('request', (r) => pending.add(r.url()));
  page.on('requestfinished', (r) => pending.delete(r.url()));
  page.on('requestfailed', (r) => pending.delete(r.url()));
  return { browser, page, errors, pending };
}

// The checks both tests end with: the two 3D views drew more than their clear colour (the
// page's `probe.colours()`), the screenshot kept, no error gathered; `fail` says what is wrong.
export async function finish(page, probe, errors, shot, fail) {
  const drawn = await page.evaluate((name) => window[name].colours(), probe);
  console.log(`colours in the chase and free views: ${drawn}`);
  if (drawn.some((n) => n < 5)) fail(`a 3D view looks empty: ${drawn} colours`);
  await page.screenshot({ path: shot });
  console.log(`screenshot: ${shot}`);
  if (errors.length) fail('console errors: ' + errors.join(' | '));
}
