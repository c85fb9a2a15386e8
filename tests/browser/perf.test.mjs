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
import { openDashboard, sleep, artifacts } from './server.mjs';
import { fullMatrix, dragTarget, pushAndPop, heapAfterGc } from './workload.mjs';

const SECONDS = Number(process.env.CAPSTACK_PERF_SECONDS || 60);
const FRAME_BUDGET_MS = 8;  // mean JS per rendered frame (state → buffers + render submission)
const APPLY_BUDGET_MS = 4;  // of which: applying a state frame to the scene's buffers
const OTHER_BUDGET_MS = 6;  // app JS outside animation frames (messages, plots, panels) per 1/60 s
const SAMPLE_SECONDS = Number(process.env.CAPSTACK_PERF_SAMPLE_SECONDS || Math.max(15, SECONDS / 20));
const PUSH_SECONDS = 10;   // a task pushed and popped this often (its gizmo created and disposed)
const HEAP_GROWTH_LIMIT = 2 * 1024 * 1024; // bytes, after GC, over the measured session

let session, page, cdp, consoleErrors;
const report = { seconds: SECONDS };
const sample = (t, h, p) => ({ t: Math.round(t), heapMB: h.used / 1e6, nodes: h.nodes, listeners: h.listeners,
  geometries: p.geometries, textures: p.textures, programs: p.programs, calls: p.calls, fps: p.fps, workMs: p.work.mean });
const fmt = (x) => `t ${x.t} s: heap ${x.heapMB.toFixed(2)} MB, DOM ${x.nodes}, listeners ${x.listeners}, ` +
  `geometries ${x.geometries}, textures ${x.textures}, programs ${x.programs}, ${x.fps.toFixed(1)} fps, JS ${x.workMs.toFixed(2)} ms/frame`;
const perf = () => page.evaluate(() => window.capstack.perf());
const heap = () => heapAfterGc(cdp);

before(async () => {
  session = await openDashboard({ server: { extra: ['--max-commands-per-second', '5000'] } });
  ({ page, errors: consoleErrors } = session);
  cdp = await page.context().newCDPSession(page);
});

after(async () => {
  if (session) assert.equal(await session.close(), 0, 'server exits cleanly');
});

test('the full collision matrix: every pair of the bundled robot evaluated and drawn', async () => {
  const { model, state } = await fullMatrix(page, session.server.url);
  assert.equal(state.objects.length, model.object_capacity);
  report.pairs = model.pairs.length;
  report.capsules = model.capsules.length;
  report.links = model.links.length;
});

test(`a ${SECONDS} s session: per-frame JS well inside 16 ms, no memory growth`, { timeout: (SECONDS + 180) * 1000 }, async () => {
  // Warm up: the first drag and the first pushed task upload the gizmos' parts and programs; the
  // plots' ring buffers and the event log fill.
  await dragTarget(page, -3, -2);
  await pushAndPop(page, 'probe');
  await sleep(8000);
  const h0 = await heap();
  const p0 = await perf();
  const t0 = Date.now();
  const timeline = [sample(0, h0, p0)];
  let k = 0, pushes = 0, nextSample = SAMPLE_SECONDS, nextPush = PUSH_SECONDS;
  while (Date.now() - t0 < SECONDS * 1000) {
    await dragTarget(page, k % 2 ? 3 : -3, k % 2 ? 2 : -2);
    k++;
    const t = (Date.now() - t0) / 1000;
    if (t >= nextPush) { await pushAndPop(page, `probe${pushes % 2}`); pushes++; nextPush += PUSH_SECONDS; }
    if (t >= nextSample && t < SECONDS - SAMPLE_SECONDS / 2) {
      timeline.push(sample(t, await heap(), await perf()));
      console.log(`# ${fmt(timeline.at(-1))}`);
      nextSample += SAMPLE_SECONDS;
    }
    await sleep(1500);
  }
  const p1 = await perf();
  const wall = (Date.now() - t0) / 1000;
  const h1 = await heap();
  timeline.push(sample(wall, h1, p1));
  const frames = p1.frames - p0.frames;
  const workMean = (p1.workTotal - p0.workTotal) / frames;
  const applyMean = p1.apply.mean; // last window (the kept frames)
  const otherPer60th = ((p1.busyTotal - p0.busyTotal) - (p1.workTotal - p0.workTotal)) / wall / 60;
  Object.assign(report, {
    wall, drags: k, pushes, frames, rafRate: frames / wall, workMeanMs: workMean, applyMeanMs: applyMean,
    otherJsMsPer60thSecond: otherPer60th, projectedMsPerFrameAt60fps: workMean + otherPer60th,
    lastWindow: { work: p1.work, apply: p1.apply, interval: p1.interval, fps: p1.fps },
    draws: p1.calls, pixelRatio: p1.pixelRatio, softwareGl: p1.software,
    heapBefore: h0, heapAfter: h1, heapGrowth: h1.used - h0.used,
    geometries: [p0.geometries, p1.geometries], textures: [p0.textures, p1.textures], programs: [p0.programs, p1.programs],
    timeline,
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
  assert.equal(p1.programs, p0.programs, 'no shader program created during the session');
  assert.ok(pushes >= 1 || SECONDS < PUSH_SECONDS, 'tasks pushed and popped');
  assert.deepEqual(consoleErrors, []);
});
