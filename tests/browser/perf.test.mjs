// The dashboard's own cost with the bundled robot and the full collision matrix (every pair
// evaluated and drawn, link frames on, a target dragged every 2 s), in headless Debian Chromium:
// the page's JS work per animation frame and all its JS per second stay well inside a 60 fps
// frame, and the JS heap (after a forced GC), DOM nodes, geometries and textures do not grow.
//   CAPSTACK_PERF_SECONDS=60 node --test tests/browser/perf.test.mjs   (default 60 s of measurement)
// Writes build/test-artifacts/dashboard-perf-session.json with every number.
//
// Headless Chromium without a GPU rasterises with SwiftShader on the CPU, so the frame *rate* there
// says little about a desktop browser; the page's own work per frame is what the page controls.
// The bounds are loose (half a 60 fps frame on average; measured 4 ms with a load average of 10 on
// 2 cores) so a loaded CI machine passes. Input handlers (gizmo, hover) are not counted.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { startServer, launchBrowser, artifacts } from './server.mjs';

const SECONDS = Number(process.env.CAPSTACK_PERF_SECONDS || 60);
const FRAME_BUDGET_MS = 8;  // mean JS per animation frame (state → buffers + render submission)
const APPLY_BUDGET_MS = 4;  // of which: applying a state frame to the scene's buffers
const OTHER_BUDGET_MS = 6;  // app JS outside animation frames (messages, plots, panels) per 1/60 s
const HEAP_GROWTH_LIMIT = 2 * 1024 * 1024; // bytes, after GC, over the measured session

let server, browser, page, cdp;
const consoleErrors = [];
const report = { seconds: SECONDS };

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
async function until(fn, what, timeout = 15000) {
  const t0 = Date.now();
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() - t0 > timeout) throw new Error(`timed out waiting for ${what}`);
    await sleep(100);
  }
}
const perf = () => page.evaluate(() => window.capstack.perf());
async function heap() {
  await cdp.send('HeapProfiler.collectGarbage');
  await sleep(200);
  await cdp.send('HeapProfiler.collectGarbage');
  const { usedSize } = await cdp.send('Runtime.getHeapUsage');
  const { nodes, jsEventListeners } = await cdp.send('Memory.getDOMCounters');
  return { used: usedSize, nodes, listeners: jsEventListeners };
}

/** Sends commands over a second WebSocket (in the page) one at a time; resolves with the replies. */
const commands = (cmds) => page.evaluate((cmds) => new Promise((resolve, reject) => {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  const replies = [];
  const next = () => {
    if (replies.length === cmds.length) { ws.close(); resolve(replies); return; }
    ws.send(JSON.stringify({ id: replies.length + 1, ...cmds[replies.length] }));
  };
  ws.onopen = next;
  ws.onmessage = (e) => {
    const m = JSON.parse(e.data);
    if (m.type !== 'ack' && m.type !== 'error') return;
    if (m.type === 'error') { reject(new Error(`${cmds[replies.length].type}: ${m.message}`)); ws.close(); return; }
    replies.push(m);
    next();
  };
  setTimeout(() => reject(new Error(`only ${replies.length} of ${cmds.length} replies`)), 60000);
}), cmds);

async function dragTarget(dx, dy) {
  const p = await page.evaluate(() => window.capstack.targetScreen('left_wrist'));
  if (!p || !p.visible) return;
  await page.mouse.move(p.x, p.y);
  await page.mouse.down();
  for (let k = 1; k <= 10; k++) { await page.mouse.move(p.x + dx * k, p.y + dy * k); await sleep(40); }
  await page.mouse.up();
}

before(async () => {
  fs.mkdirSync(artifacts, { recursive: true });
  server = await startServer({ extra: ['--max-commands-per-second', '5000'] });
  browser = await launchBrowser();
  page = browser.context.pages()[0] || (await browser.context.newPage());
  page.on('console', (m) => { if (m.type() === 'error') consoleErrors.push(m.text()); });
  page.on('pageerror', (e) => consoleErrors.push(`pageerror: ${e.message}`));
  await page.goto(server.url, { waitUntil: 'load' });
  await until(() => page.evaluate(() => window.capstack && window.capstack.ready()), 'the dashboard to be ready', 30000);
  cdp = await page.context().newCDPSession(page);
});

after(async () => {
  if (browser) await browser.close();
  if (server) assert.equal(await server.stop(), 0, 'server exits cleanly');
});

test('the full collision matrix: every pair of the bundled robot evaluated and drawn', async () => {
  const model = await (await fetch(new URL('api/model', server.url))).json();
  // Fill every object slot, then widen every pair's influence distance so that no pair is culled.
  const objects = [];
  for (let k = 0; k < model.object_capacity; k++) {
    const a = (2 * Math.PI * k) / model.object_capacity;
    objects.push({ type: 'set_object', name: `obstacle${k}`, position: [0.9 * Math.cos(a), 0.9 * Math.sin(a), 0.6 + 0.1 * k],
      shape: k % 2 ? { type: 'box', size: [0.1, 0.15, 0.2] } : { type: 'sphere', radius: 0.06 } });
  }
  const acks = await commands([{ type: 'take_operator' }, ...objects]);
  const nameOfSlot = new Map(acks.slice(1).map((a, k) => [a.slot, objects[k].name]));
  const widen = model.pairs.map((p) => ({ type: 'update_pair', a: p.a, b: p.b ?? nameOfSlot.get(p.object_slot), params: { d_i: 4.0 } }));
  await commands([{ type: 'take_operator' }, ...widen, { type: 'release_operator' }]);
  const s = await until(async () => {
    const st = await page.evaluate(() => window.capstack.lastState());
    return st.pairs.length === model.pairs.length ? st : null;
  }, 'every pair evaluated');
  assert.equal(s.objects.length, model.object_capacity);
  await until(async () => (await page.evaluate(() => window.capstack.pairLineCount())) === model.pairs.length, 'a line per pair');
  report.pairs = model.pairs.length;
  report.capsules = model.capsules.length;
  report.links = model.links.length;
  // The operator's view: link frames on, holding the role (heartbeats, target streaming).
  await page.check('#opt-frames');
  await page.click('#btn-operator');
  await until(() => page.evaluate(() => window.capstack.role() === 'operator'), 'the operator role');
});

test(`a ${SECONDS} s session: per-frame JS well inside 16 ms, no memory growth`, { timeout: (SECONDS + 120) * 1000 }, async () => {
  // Warm up: the first drag uploads the gizmo's parts; plots' ring buffers and the event log fill.
  await dragTarget(-3, -2);
  await sleep(8000);
  const h0 = await heap();
  const p0 = await perf();
  const t0 = Date.now();
  let k = 0;
  while (Date.now() - t0 < SECONDS * 1000) {
    await dragTarget(k % 2 ? 3 : -3, k % 2 ? 2 : -2);
    k++;
    await sleep(1500);
  }
  const p1 = await perf();
  const wall = (Date.now() - t0) / 1000;
  const h1 = await heap();
  const frames = p1.frames - p0.frames;
  const workMean = (p1.workTotal - p0.workTotal) / frames;
  const applyMean = p1.apply.mean; // last window (the kept frames)
  const otherPer60th = ((p1.busyTotal - p0.busyTotal) - (p1.workTotal - p0.workTotal)) / wall / 60;
  Object.assign(report, {
    wall, drags: k, frames, rafRate: frames / wall, workMeanMs: workMean, applyMeanMs: applyMean,
    otherJsMsPer60thSecond: otherPer60th, projectedMsPerFrameAt60fps: workMean + otherPer60th,
    lastWindow: { work: p1.work, apply: p1.apply, interval: p1.interval, fps: p1.fps },
    draws: p1.calls, pixelRatio: p1.pixelRatio, softwareGl: p1.software,
    heapBefore: h0, heapAfter: h1, heapGrowth: h1.used - h0.used,
    geometries: [p0.geometries, p1.geometries], textures: [p0.textures, p1.textures], programs: [p0.programs, p1.programs],
  });
  fs.writeFileSync(path.join(artifacts, 'dashboard-perf-session.json'), JSON.stringify(report, null, 2));
  console.log(`# dashboard perf: ${frames} frames in ${wall.toFixed(0)} s (${report.rafRate.toFixed(1)} fps), ` +
    `JS ${workMean.toFixed(2)} ms/frame (p95 ${p1.work.p95.toFixed(2)}; state apply ${applyMean.toFixed(2)}), ` +
    `other app JS ${otherPer60th.toFixed(2)} ms per 1/60 s, ` +
    `heap ${(h0.used / 1e6).toFixed(2)} → ${(h1.used / 1e6).toFixed(2)} MB, DOM nodes ${h0.nodes} → ${h1.nodes}`);
  assert.ok(frames > wall, `the page keeps rendering (${frames} frames)`);
  assert.ok(workMean < FRAME_BUDGET_MS, `mean JS per frame ${workMean.toFixed(2)} ms`);
  assert.ok(applyMean < APPLY_BUDGET_MS, `mean state apply ${applyMean.toFixed(2)} ms`);
  assert.ok(otherPer60th < OTHER_BUDGET_MS, `other app JS ${otherPer60th.toFixed(2)} ms per 1/60 s`);
  assert.ok(h1.used - h0.used < HEAP_GROWTH_LIMIT, `JS heap grew by ${((h1.used - h0.used) / 1e6).toFixed(2)} MB`);
  assert.ok(h1.nodes <= h0.nodes + 50, `DOM nodes ${h0.nodes} → ${h1.nodes}`);
  assert.equal(p1.geometries, p0.geometries, 'no geometry created during the session');
  assert.equal(p1.textures, p0.textures, 'no texture created during the session');
  assert.deepEqual(consoleErrors, []);
});
