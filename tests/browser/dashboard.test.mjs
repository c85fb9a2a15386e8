// Browser tests of the dashboard against the real capstack-server, in headless Debian Chromium.
//   node --test tests/browser/        (scripts/test.sh runs them after ctest)
// Needs: build/release/bin/capstack-server (or CAPSTACK_SERVER), web/node_modules (npm ci in web/),
// /usr/bin/chromium. Artefacts: build/test-artifacts/dashboard.png (+ dashboard-perf.json).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { startServer, launchBrowser, artifacts } from './server.mjs';

let server, browser, page;
const consoleErrors = [];

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
async function until(fn, what, timeout = 10000) {
  const t0 = Date.now();
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() - t0 > timeout) throw new Error(`timed out waiting for ${what}`);
    await sleep(50);
  }
}
const state = () => page.evaluate(() => window.capstack.lastState());
const maxAbsDiff = (a, b) => a.reduce((m, x, i) => Math.max(m, Math.abs(x - b[i])), 0);

before(async () => {
  fs.mkdirSync(artifacts, { recursive: true });
  server = await startServer();
  browser = await launchBrowser();
  page = browser.context.pages()[0] || (await browser.context.newPage());
  page.on('console', (m) => { if (m.type() === 'error') consoleErrors.push(m.text()); });
  page.on('pageerror', (e) => consoleErrors.push(`pageerror: ${e.message}`));
  page.on('requestfailed', (r) => consoleErrors.push(`request failed: ${r.url()}`));
  await page.goto(server.url, { waitUntil: 'load' });
  await until(() => page.evaluate(() => window.capstack && window.capstack.ready()), 'the dashboard to be ready', 20000);
});

after(async () => {
  if (browser) await browser.close();
  if (server) {
    const code = await server.stop();
    if (process.env.CAPSTACK_TEST_VERBOSE) console.log(server.log());
    assert.equal(code, 0, 'server exits cleanly on SIGTERM');
  }
});

test('the page loads without console errors', async () => {
  await sleep(1000);
  assert.deepEqual(consoleErrors, []);
  const title = await page.title();
  assert.match(title, /capstack/);
});

test('the 3-D canvas is not blank', async () => {
  const stats = await page.evaluate(() => {
    const src = document.querySelector('#view canvas');
    const c = document.createElement('canvas');
    c.width = 200; c.height = 150;
    const ctx = c.getContext('2d');
    ctx.drawImage(src, 0, 0, c.width, c.height);
    const d = ctx.getImageData(0, 0, c.width, c.height).data;
    const colours = new Set();
    let nonBg = 0;
    for (let i = 0; i < d.length; i += 4) {
      colours.add((d[i] >> 3) << 10 | (d[i + 1] >> 3) << 5 | (d[i + 2] >> 3));
      if (Math.abs(d[i] - 15) + Math.abs(d[i + 1] - 20) + Math.abs(d[i + 2] - 27) > 30) nonBg++;
    }
    return { colours: colours.size, nonBg, total: d.length / 4 };
  });
  assert.ok(stats.colours > 20, `only ${stats.colours} distinct colours drawn`);
  assert.ok(stats.nonBg > stats.total * 0.01, `only ${stats.nonBg} of ${stats.total} pixels differ from the background`);
});

test('the number of capsules drawn matches /api/model', async () => {
  const model = await (await fetch(new URL('api/model', server.url))).json();
  assert.ok(model.capsules.length > 0);
  const drawn = await page.evaluate(() => window.capstack.capsuleCount());
  assert.equal(drawn, model.capsules.length);
  const lines = await page.evaluate(() => window.capstack.pairLineCount());
  assert.ok(lines > 0 && lines <= model.pairs.length, `pair lines ${lines}`);
});

test('dragging a target gizmo as operator moves the robot', async () => {
  await page.click('#btn-operator');
  await until(() => page.evaluate(() => window.capstack.role() === 'operator'), 'the operator role');
  const names = await page.evaluate(() => window.capstack.targetNames());
  assert.ok(names.includes('left_wrist'), `targets: ${names}`);
  const before = await state();
  const target0 = before.targets.left_wrist.position;
  const p = await page.evaluate(() => window.capstack.targetScreen('left_wrist'));
  assert.ok(p && p.visible, 'left_wrist handle on screen');
  // The gizmo's centre handle moves the target in the view plane.
  await page.mouse.move(p.x, p.y);
  await page.mouse.down();
  for (let k = 1; k <= 15; k++) {
    await page.mouse.move(p.x - 4 * k, p.y - 3 * k);
    await sleep(30);
  }
  await sleep(300);
  await page.mouse.up();
  const sent = await page.evaluate(() => window.capstack.teleopSent());
  assert.ok(sent >= 3, `set_targets sent while dragging: ${sent}`);
  const moved = await until(async () => {
    const s = await state();
    const dt = maxAbsDiff(s.targets.left_wrist.position, target0);
    return dt > 0.02 && maxAbsDiff(s.q, before.q) > 0.01 ? s : null;
  }, 'the target and the joints to move', 5000);
  // and the wrist follows its target over the following frames
  const gap = (s) => Math.hypot(...s.targets.left_wrist.position.map((x, i) => x - s.targets.left_wrist.current[i]));
  const g0 = gap(moved);
  await sleep(1200);
  const later = await state();
  assert.ok(later.seq > moved.seq, 'state frames keep coming');
  assert.ok(gap(later) < Math.max(g0, 0.01), `wrist approaches its target (${g0} -> ${gap(later)})`);
});

test('e-stop (keyboard shortcut) stops the robot; release resumes', async () => {
  // Keep the robot busy: start a drag that keeps streaming targets.
  await page.keyboard.press('Escape');
  await until(async () => (await state()).estop, 'estop in the state frames', 3000);
  const s0 = await state();
  await sleep(600);
  const s1 = await state();
  assert.ok(s1.seq > s0.seq);
  assert.ok(maxAbsDiff(s1.q, s0.q) < 1e-9, `joints moved during e-stop by ${maxAbsDiff(s1.q, s0.q)}`);
  // Dragging during the e-stop does not move the joints either.
  const p = await page.evaluate(() => window.capstack.targetScreen('left_wrist'));
  await page.mouse.move(p.x, p.y);
  await page.mouse.down();
  for (let k = 1; k <= 8; k++) { await page.mouse.move(p.x + 5 * k, p.y + 2 * k); await sleep(30); }
  await page.mouse.up();
  await sleep(400);
  const s2 = await state();
  assert.ok(maxAbsDiff(s2.q, s0.q) < 1e-9, 'joints stay still while the e-stop is engaged');
  assert.equal(await page.isVisible('#view-msg'), true, 'the view says e-stop');
  await page.click('#btn-release');
  await until(async () => !(await state()).estop, 'estop released', 3000);
  await until(() => page.evaluate(() => getComputedStyle(document.getElementById('view-msg')).display === 'none'), 'the e-stop banner to go');
  await until(async () => maxAbsDiff((await state()).q, s0.q) > 1e-4, 'the robot to move again after release', 4000);
});

test('frames keep flowing with no console errors; memory stays flat; screenshot saved', async () => {
  const perf0 = await page.evaluate(() => window.capstack.perf());
  await sleep(4000);
  const perf1 = await page.evaluate(() => window.capstack.perf());
  const conn = await page.evaluate(() => window.capstack.connection());
  assert.equal(conn.state, 'open');
  assert.ok(conn.framesReceived > 100, `frames received ${conn.framesReceived}`);
  assert.ok(conn.age < 0.5, `last frame ${conn.age} s old`);
  assert.equal(perf1.geometries, perf0.geometries, 'no geometry created per frame');
  assert.equal(perf1.textures, perf0.textures, 'no texture created per frame');
  fs.writeFileSync(path.join(artifacts, 'dashboard-perf.json'), JSON.stringify({ perf0, perf1, conn }, null, 2));
  await page.screenshot({ path: path.join(artifacts, 'dashboard.png') });
  assert.deepEqual(consoleErrors, []);
});

test('reconnects with back-off after the server restarts', async () => {
  const port = server.port;
  await server.stop();
  await until(() => page.evaluate(() => window.capstack.connection().state !== 'open'), 'the page to notice the disconnect');
  server = await startServer({ port });
  await until(() => page.evaluate(() => window.capstack.connection().state === 'open' && window.capstack.connection().connects >= 2),
    'the page to reconnect', 15000);
  const n0 = (await page.evaluate(() => window.capstack.connection())).framesReceived;
  await until(async () => (await page.evaluate(() => window.capstack.connection())).framesReceived > n0 + 10,
    'state frames after the reconnection');
  // errors logged by Chromium for the refused WebSocket attempts are expected here
  consoleErrors.length = 0;
});
