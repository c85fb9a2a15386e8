// Browser tests of the dashboard against the real capstack-server, in headless Debian Chromium.
//   node --test tests/browser/        (scripts/test.sh runs them after ctest)
// Needs: build/release/bin/capstack-server (or CAPSTACK_SERVER), web/node_modules (npm ci in web/),
// /usr/bin/chromium. Artefacts: build/test-artifacts/dashboard.png (+ dashboard-perf.json).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { startServer, openDashboard, sleep, until as untilFor, artifacts } from './server.mjs';

let session, server, page, consoleErrors;
const until = (fn, what, timeout = 10000) => untilFor(fn, what, timeout);
const state = () => page.evaluate(() => window.capstack.lastState());
const maxAbsDiff = (a, b) => a.reduce((m, x, i) => Math.max(m, Math.abs(x - b[i])), 0);

before(async () => {
  session = await openDashboard({ readyTimeout: 20000 });
  ({ server, page, errors: consoleErrors } = session);
});

after(async () => {
  session.server = server; // restarted by the reconnection test
  const code = await session.close();
  if (process.env.CAPSTACK_TEST_VERBOSE) console.log(server.log());
  assert.equal(code, 0, 'server exits cleanly on SIGTERM');
});

test('the page loads without console errors', async () => {
  await sleep(1000);
  assert.deepEqual(consoleErrors, []);
  const title = await page.title();
  assert.match(title, /capstack/);
});

test('the 3-D canvas is not blank', async () => {
  const stats = await page.evaluate(() => window.capstack.canvasStats());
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

test('link frames on demand: one triad per link at the link poses of the state frames', async () => {
  const model = await (await fetch(new URL('api/model', server.url))).json();
  assert.equal((await page.evaluate(() => window.capstack.linkFrames())).count, 0, 'hidden by default');
  await page.check('#opt-frames');
  const f = await until(async () => {
    const r = await page.evaluate(() => ({ f: window.capstack.linkFrames(), s: window.capstack.lastState() }));
    return r.f.count ? r : null;
  }, 'link frames drawn');
  assert.equal(f.f.count, model.links.length);
  assert.equal(f.s.links.length, model.links.length);
  const root = model.links.findIndex((l) => l.parent === null);
  assert.ok(maxAbsDiff(f.f.origins[root], [0, 0, 0]) < 1e-9, 'the root link is the world frame');
  // Each triad sits at its link's origin (the robot moves slowly here: a loose tolerance).
  for (let k = 0; k < model.links.length; k++) {
    assert.ok(maxAbsDiff(f.f.origins[k], f.s.links[k].slice(0, 3)) < 0.02, `link ${model.links[k].name}`);
  }
  await page.uncheck('#opt-frames');
  assert.equal((await page.evaluate(() => window.capstack.linkFrames())).count, 0);
});

/** Runs commands as a second client (its own session, in the page) that takes and gives back the operator role. */
const asOtherClient = (cmds) => page.evaluate((cmds) => new Promise((resolve, reject) => {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  const all = [{ type: 'take_operator' }, ...cmds, { type: 'release_operator' }];
  const acks = [];
  ws.onopen = () => all.forEach((c, k) => ws.send(JSON.stringify({ id: k + 1, ...c })));
  ws.onmessage = (e) => {
    const m = JSON.parse(e.data);
    if (m.type === 'error') reject(new Error(JSON.stringify(m)));
    if (m.type === 'ack') { acks.push(m); if (acks.length === all.length) { ws.close(); resolve(acks); } }
  };
  setTimeout(() => reject(new Error(`only ${acks.length} acks`)), 8000);
}), cmds);

test('closest-point lines and capsules are coloured by distance relative to d_s and d_i', async () => {
  const model = await (await fetch(new URL('api/model', server.url))).json();
  // A small ball inside an arm capsule: its object pair is inside d_s (red).
  const ci = model.capsules.findIndex((c) => /arm_right/.test(c.name));
  assert.ok(ci >= 0);
  const c = (await state()).capsules[ci];
  const centre = [(c[0] + c[3]) / 2, (c[1] + c[4]) / 2, (c[2] + c[5]) / 2];
  await asOtherClient([{ type: 'set_object', name: 'probe', position: centre, shape: { type: 'sphere', radius: 0.02 } }]);
  const { NEAR: RED, FAR: GREEN, ACTING } = await import('../../web/src/colors.js');
  const lines = await until(async () => {
    const ls = await page.evaluate(() => { const out = []; for (let k = 0; k < window.capstack.pairLineCount(); k++) out.push(window.capstack.pairLine(k)); return out; });
    return ls.some((l) => l.d !== null && model.pairs[l.pair].b === null && l.d <= model.pairs[l.pair].d_s) ? ls : null;
  }, 'a red object pair line');
  const bands = [0, 0, 0];
  for (const l of lines) {
    const p = model.pairs.find((x) => x.index === l.pair);
    const rgb = l.rgba.slice(0, 3);
    if (l.d <= p.d_s) { bands[0]++; assert.ok(maxAbsDiff(rgb, RED) < 1e-3, `${p.name} d=${l.d} inside d_s is red: ${rgb}`); }
    else if (l.d >= p.d_i) { bands[2]++; assert.ok(maxAbsDiff(rgb, GREEN) < 1e-3, `${p.name} d=${l.d} beyond d_i is the far colour: ${rgb}`); assert.ok(l.rgba[3] < 0.9, 'and fainter'); }
    else {
      bands[1]++;
      // between the acting (yellow) and the far colour, channel by channel
      const between = rgb.every((x, c) => x >= Math.min(ACTING[c], GREEN[c]) - 1e-3 && x <= Math.max(ACTING[c], GREEN[c]) + 1e-3);
      assert.ok(maxAbsDiff(rgb, RED) > 0.05 && between, `${p.name} d=${l.d} between d_s and d_i is yellow→far: ${rgb}`);
    }
  }
  assert.ok(bands[0] >= 1 && bands[2] >= 1, `bands red/amber/green: ${bands}`);
  // The capsule that holds the ball is tinted red; the tint follows the closest pair of each capsule.
  const tint = await page.evaluate((i) => window.capstack.capsuleColor(i), ci);
  assert.ok(maxAbsDiff(tint, RED) < 1e-3, `capsule ${model.capsules[ci].name} tinted red: ${tint}`);
  await asOtherClient([{ type: 'remove_object', name: 'probe' }]);
  await until(() => page.evaluate(() => window.capstack.objectCount() === 0), 'the probe removed');
  await until(async () => maxAbsDiff(await page.evaluate((i) => window.capstack.capsuleColor(i), ci), RED) > 0.05, 'the red tint to go');
});

test('hovering a closest-point line shows its pair and distance', async () => {
  const n = await page.evaluate(() => window.capstack.pairLineCount());
  let shown = null;
  for (let k = 0; k < n && !shown; k++) {
    const p = await page.evaluate((i) => window.capstack.pairLineScreen(i), k);
    if (!p || !p.visible) continue;
    await page.mouse.move(p.x, p.y);
    await sleep(50);
    const text = await page.evaluate(() => { const t = document.querySelector('.tooltip'); return t.hidden ? null : t.textContent; });
    if (text) shown = text;
  }
  assert.ok(shown, 'a tooltip appeared over some pair line');
  assert.match(shown, /\|.*d = -?\d+\.\d cm.*d_s/s);
  await page.mouse.move(5, 400);
});

test('the panels show the link, the controller and the sensors', async () => {
  await until(async () => /ms/.test(await page.textContent('#conn-rtt')), 'a round-trip time');
  assert.match(await page.textContent('#conn-age'), /ms ago/);
  assert.match(await page.textContent('#conn-frames'), /received · \d+ Hz/);
  assert.match(await page.textContent('#conn-dropped'), /^\d+ frames?$/);
  await page.click('#btn-details');
  await until(async () => /priority levels/.test(await page.textContent('#status-details')), 'the status details');
  await page.click('#btn-details');
  assert.equal(await page.isVisible('#status-details'), false);
  const model = await (await fetch(new URL('api/model', server.url))).json();
  assert.equal(await page.locator('#stack .level').count(), model.stack.length);
  assert.equal(await page.textContent('#skeleton-status'), 'no stream');
  assert.equal(await page.textContent('#camera-status'), 'no stream');
});

test('dragging a target gizmo as operator moves the robot', async () => {
  await page.click('#btn-operator');
  await until(() => page.evaluate(() => window.capstack.role() === 'operator'), 'the operator role');
  // Holding the role: the page's heartbeats keep the lease alive, the watchdog does not lapse.
  await sleep(1500);
  const held = await state();
  const session = (await page.evaluate(() => window.capstack.connection())).session;
  assert.equal(held.operator, session);
  assert.equal(held.watchdog, false, 'the lease is kept alive while the page holds the role');
  assert.match(await page.textContent('#role-badge'), /you are the operator/);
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
  // At a steady rate (40 ms nominal): never faster than the period, and no slower than the page's
  // own main thread lets its timers run — on a machine without a GPU every rendered frame blocks
  // the main thread for the WebGL readback, so the bound follows the measured frame interval.
  const times = await page.evaluate(() => window.capstack.teleopTimes());
  const frame = (await page.evaluate(() => window.capstack.perf())).interval.p50;
  const gaps = times.slice(1).map((t, k) => t - times[k]).sort((a, b) => a - b);
  const median = gaps[Math.floor(gaps.length / 2)];
  const slowest = Math.max(100, 2 * frame + 40);
  assert.ok(median >= 35 && median <= slowest,
    `median gap between set_targets ${median} ms (${gaps.length} gaps; bound ${slowest.toFixed(0)} ms, frame interval ${frame.toFixed(1)} ms)`);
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
  assert.ok(gap(later) <= Math.max(g0, 0.01) + 0.005, `wrist approaches its target (${g0} -> ${gap(later)})`);
});

test('live plots: pair distances with d_s/d_i lines, task errors, tick and solve time', async () => {
  const plots = await until(async () => {
    const p = await page.evaluate(() => window.capstack.plots());
    return p.dist.series.some((s) => s.size > 20) && p.err.series.some((s) => s.name === 'left_wrist' && s.size > 20) ? p : null;
  }, 'plotted samples');
  assert.ok(plots.dist.series.length >= 1 && plots.dist.series.length <= 3, 'the three closest pairs at start');
  assert.ok(plots.dist.refs.some((r) => /^d_s /.test(r)) && plots.dist.refs.some((r) => /^d_i /.test(r)), `refs ${plots.dist.refs}`);
  const timing = plots.time.series.map((s) => s.name);
  for (const n of ['tick', 'solve', 'distances']) assert.ok(timing.includes(n), `timing series ${timing}`);
  assert.ok(plots.time.series.every((s) => s.size > 20 && s.last > 0 && s.last < 0.05), 'timing samples in seconds');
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
  // the big button does the same
  await page.click('#btn-estop');
  await until(async () => (await state()).estop, 'estop from the button', 3000);
  await page.click('#btn-release');
  await until(async () => !(await state()).estop, 'estop released again', 3000);
  await until(() => page.evaluate(() => getComputedStyle(document.getElementById('view-msg')).display === 'none'), 'the e-stop banner to go');
  await until(async () => maxAbsDiff((await state()).q, s0.q) > 1e-4, 'the robot to move again after release', 4000);
});

const model = async () => (await fetch(new URL('api/model', server.url))).json();
const names = (stack) => stack.map((lv) => lv.map((t) => t.name));

test('the stack panel pushes, moves, edits and pops tasks like the SoT', async () => {
  assert.equal(await page.evaluate(() => window.capstack.role()), 'operator');
  const m0 = await model();
  const geometries0 = (await page.evaluate(() => window.capstack.perf())).geometries;
  const targets0 = (await page.evaluate(() => window.capstack.targetNames())).length;
  await page.click('#btn-push-toggle');
  await page.fill('#push-form input[name=name]', 'grab');
  await page.selectOption('#push-form select[name=type]', 'position');
  await page.selectOption('#push-form select[name=link]', 'arm_right_tool_link');
  await page.click('#push-form button[type=submit]');
  const expected = [...names(m0.stack), ['grab']];
  await until(async () => JSON.stringify(await page.evaluate(() => window.capstack.stackNames())) === JSON.stringify(expected),
    'the pushed task in the panel');
  assert.deepEqual(names((await model()).stack), expected);
  // ↑: a level of its own above (swaps with the level above); ⇡: joins the level above
  await page.click('#stack .task[data-task=grab] button[data-act=up]');
  await until(async () => names((await model()).stack).at(-2)[0] === 'grab', 'grab moved up');
  await until(async () => (await page.evaluate(() => window.capstack.stackNames())).at(-2)[0] === 'grab', 'the panel to follow');
  await page.click('#stack .task[data-task=grab] button[data-act=share]');
  await until(async () => names((await model()).stack).some((lv) => lv.length === 2 && lv.includes('grab')), 'grab shares a level');
  await until(async () => (await page.evaluate(() => window.capstack.stackNames())).some((lv) => lv.length === 2 && lv.includes('grab')), 'the panel to follow');
  // gain edit -> update_task
  const gain = '#stack .task[data-task=left_wrist] input[data-param=gain]';
  await page.fill(gain, '7');
  await page.press(gain, 'Enter');
  await until(async () => (await model()).stack.flat().find((t) => t.name === 'left_wrist').gain === 7, 'the new gain');
  await page.fill(gain, String(m0.stack.flat().find((t) => t.name === 'left_wrist').gain));
  await page.press(gain, 'Enter');
  // remove grab, then pop + push back the last task to leave the stack as it was
  await page.click('#stack .task[data-task=grab] button[data-act=remove]');
  await until(async () => JSON.stringify(names((await model()).stack)) === JSON.stringify(names(m0.stack)), 'the original stack');
  // the removed task's gizmo is gone and its geometries are disposed
  await until(async () => (await page.evaluate(() => window.capstack.targetNames())).length === targets0, 'the gizmo of grab removed');
  await until(async () => (await page.evaluate(() => window.capstack.perf())).geometries <= geometries0,
    `geometries back to ${geometries0}`, 3000);
  await page.click('#btn-pop');
  await until(async () => (await model()).stack.length === m0.stack.length - 1, 'pop');
  await until(async () => (await page.evaluate(() => window.capstack.stackNames())).length === m0.stack.length - 1, 'the panel after pop');
});

test('the collision matrix toggles a pair and edits its parameters', async () => {
  const m0 = await model();
  const pair = m0.pairs.find((p) => p.b !== null && p.enabled);
  const c = await page.evaluate((i) => window.capstack.matrixCell(i), pair.index);
  assert.ok(c, 'the pair has a cell');
  // Clicked relative to the canvas where it is at the time of the click (playwright waits for it
  // to be stable): the panels above it may change height with the state frames.
  const cell = { position: { x: c.offsetX, y: c.offsetY } };
  await page.locator('#matrix').click({ ...cell, modifiers: ['Shift'] });
  await until(async () => (await model()).pairs.find((p) => p.index === pair.index).enabled === false, 'the pair disabled');
  await page.locator('#matrix').click(cell);
  await until(() => page.isVisible('#pair-editor'), 'the pair editor');
  assert.equal(await page.textContent('#pe-name'), pair.name);
  await until(async () => !(await page.isChecked('#pe-enabled')), 'the editor to show it disabled');
  await page.check('#pe-enabled');
  await page.fill('#pe-ds', '0.05');
  await page.fill('#pe-di', '0.2');
  // Ticking "enabled" sent enable_pair; its pair_updated event reloads the model while the user
  // types. The typed values must survive that reload (they did not: the flake of this test).
  await until(async () => (await model()).pairs.find((p) => p.index === pair.index).enabled, 'the pair enabled');
  await sleep(500);
  assert.equal(await page.inputValue('#pe-ds'), '0.05', 'the typed d_s survives a model reload');
  await page.click('#pe-apply');
  await until(async () => {
    const p = (await model()).pairs.find((x) => x.index === pair.index);
    return p.enabled && Math.abs(p.d_s - 0.05) < 1e-12 && Math.abs(p.d_i - 0.2) < 1e-12;
  }, 'the pair enabled with d_s 0.05, d_i 0.2');
});

test('external objects are drawn with their shapes', async () => {
  // A second client (in the page, its own session) places a box and a sphere while it holds the role.
  await page.click('#btn-operator'); // give back
  await until(() => page.evaluate(() => window.capstack.role() === 'observer'), 'the role given back');
  const ok = await page.evaluate(() => new Promise((resolve, reject) => {
    const ws = new WebSocket(`ws://${location.host}/ws`);
    let id = 0;
    const send = (type, f = {}) => ws.send(JSON.stringify({ type, id: ++id, ...f }));
    ws.onopen = () => {
      send('take_operator');
      send('set_object', { name: 'ball', position: [0.5, 0.25, 1.1], shape: { type: 'sphere', radius: 0.08 } });
      send('set_object', { name: 'crate', position: [0.6, -0.3, 0.9], shape: { type: 'box', size: [0.2, 0.2, 0.2] } });
      send('release_operator');
    };
    const acks = [];
    ws.onmessage = (e) => {
      const m = JSON.parse(e.data);
      if (m.type === 'error') reject(new Error(JSON.stringify(m)));
      if (m.type === 'ack') { acks.push(m.command); if (acks.length === 4) { ws.close(); resolve(acks); } }
    };
    setTimeout(() => reject(new Error('no acks: ' + acks)), 5000);
  }));
  assert.equal(ok.length, 4);
  await until(() => page.evaluate(() => window.capstack.objectCount() === 2), 'two objects drawn');
  await page.click('#btn-operator'); // take the role back for the tests that follow
  await until(() => page.evaluate(() => window.capstack.role() === 'operator'), 'the operator role again');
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

test('reconnects with back-off after the server restarts and restores the subscription', async () => {
  await page.selectOption('#sel-rate', '10');
  await until(async () => (await page.evaluate(() => window.capstack.connection().subscription.rate)) === 10, 'the 10 Hz subscription');
  const port = server.port;
  await server.stop();
  await until(() => page.evaluate(() => window.capstack.connection().state !== 'open'), 'the page to notice the disconnect');
  await sleep(2500); // a few refused attempts
  assert.match(await page.textContent('#conn-pill'), /reconnecting|connecting/, 'the panel says so');
  server = await startServer({ port });
  await until(() => page.evaluate(() => window.capstack.connection().state === 'open' && window.capstack.connection().connects >= 2),
    'the page to reconnect', 15000);
  // Exponential back-off: 0.25 s first, then doubling (±20 % jitter).
  const delays = (await page.evaluate(() => window.capstack.connection())).lastBackoff;
  assert.ok(delays.length >= 3, `reconnection attempts ${delays}`);
  assert.ok(delays[0] >= 0.2 && delays[0] <= 0.3, `first delay ${delays[0]} s`);
  for (let k = 1; k < delays.length; k++) {
    assert.ok(delays[k] >= 1.3 * delays[k - 1] || delays[k] >= 8 * 0.8, `delays grow: ${delays.map((d) => d.toFixed(2))}`);
  }
  const n0 = (await page.evaluate(() => window.capstack.connection())).framesReceived;
  await until(async () => (await page.evaluate(() => window.capstack.connection())).framesReceived > n0 + 10,
    'state frames after the reconnection');
  await sleep(2500);
  const rate = (await page.evaluate(() => window.capstack.connection())).rate;
  assert.ok(rate > 5 && rate < 16, `the 10 Hz subscription is restored (receiving ${rate.toFixed(1)} Hz)`);
  // errors logged by Chromium for the refused WebSocket attempts are expected here
  consoleErrors.length = 0;
});

// The dynamic resolution's policy (web/src/resolution.js) against simulated pages: frame rate as a
// function of the pixel ratio (capped at the 60 Hz display), one check per second.
test('dynamic resolution settles instead of oscillating', async () => {
  const { ResolutionGovernor } = await import('../../web/src/resolution.js');
  const run = (fpsAt, seconds = 600, busyAt = () => true) => {
    const g = new ResolutionGovernor({ max: 1, min: 0.5 });
    const changes = [], levels = [];
    let slowSeconds = 0;
    for (let t = 0; t < seconds; t++) {
      const pr = g.ratio, fps = Math.min(60, fpsAt(pr, t));
      if (fps < 50) slowSeconds++;
      const next = g.update(t * 1000, fps, busyAt(t));
      if (next !== pr) changes.push(t);
      levels.push(next);
    }
    return { changes, levels, slowSeconds, final: g.ratio };
  };
  // like the 1600×1000 window on a software rasteriser: 43 fps at ×1, 53 at ×0.75, 60 at ×0.5
  const sw = run((pr) => (pr > 0.9 ? 43 : pr > 0.6 ? 53 : 60));
  assert.equal(sw.final, 0.75, 'settles at the highest level that keeps up');
  assert.ok(sw.changes.filter((t) => t >= 300).length <= 4, `at most two probes of ×1 in the last 5 minutes: ${sw.changes}`);
  assert.ok(sw.slowSeconds < 0.05 * 600, `slow for ${sw.slowSeconds} of 600 s`);
  // fast enough everywhere: stays at full resolution
  assert.deepEqual(run(() => 60).changes, []);
  // too slow everywhere: goes down to the minimum and stays there
  const slow = run(() => 20);
  assert.equal(slow.final, 0.5);
  assert.equal(slow.changes.length, 2);
  // a burst of load (30 s at half the speed) lowers it; full resolution is back soon after
  const burst = run((pr, t) => (t >= 60 && t < 90 ? 30 / pr : 60), 200);
  assert.ok(burst.levels[89] < 1, 'lowered under load');
  assert.equal(burst.levels.findIndex((l, t) => t >= 90 && l === 1) <= 100, true, 'back at ×1 within 10 s');
  assert.equal(burst.final, 1);
  // a page that is not asked to render every frame (a 30 Hz stream) is not lowered
  assert.deepEqual(run(() => 30, 120, () => false).changes, []);
});
