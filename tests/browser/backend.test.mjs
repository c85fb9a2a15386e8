// The dashboard on a measuring robot backend (docs/dashboard.md, "Robot backends"), against the
// real server with --backend mujoco: the status bar names the backend and says it is healthy, the
// commanded robot is drawn as a ghost that differs from the measured robot while it moves, the
// tracking error is plotted per joint; with servos too weak to hold the arms (the fault of
// tests/api/test_robot_backend.py) the status bar shows the fault and its cause.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { openDashboard, until, root, artifacts } from './server.mjs';

const hook = (page, name, ...args) => page.evaluate(([n, a]) => window.capstack[n](...a), [name, args]);

/** Streams set_targets for `ms` from a second session in the page (it takes the operator role). */
const drive = (page, ms) => page.evaluate((ms) => new Promise((resolve, reject) => {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  let k = 0, timer = null;
  ws.onopen = () => {
    ws.send(JSON.stringify({ id: 'op', type: 'take_operator' }));
    const t0 = performance.now();
    timer = setInterval(() => {
      const a = (performance.now() - t0) / 1000;
      ws.send(JSON.stringify({ id: ++k, type: 'set_targets', targets: { left_wrist: { position: [0.35 + 0.1 * Math.sin(3 * a), 0.3, 1.1 + 0.1 * Math.cos(3 * a)] } } }));
      if (performance.now() - t0 > ms) { clearInterval(timer); ws.close(); resolve(k); }
    }, 20);
  };
  ws.onmessage = (e) => { const m = JSON.parse(e.data); if (m.type === 'error') { clearInterval(timer); reject(new Error(e.data)); } };
}), ms);

test('MuJoCo backend: backend health, commanded ghost, tracking error per joint', { timeout: 90000 }, async () => {
  const s = await openDashboard({ server: { extra: ['--backend', 'mujoco'] } });
  try {
    const { page } = s;
    const st = await until(async () => { const x = await hook(page, 'status'); return x.health === 'ok' ? x : null; }, 'backend ok');
    assert.match(st.backend, /MuJoCo/);
    assert.match(await page.textContent('#robot-badge'), /^MuJoCo physics · ok$/);
    assert.ok(await page.isVisible('#opt-ghost'), 'the ghost toggle shows for a measuring backend');
    assert.ok(await page.isVisible('#plot-track'), 'the tracking plot shows');
    assert.ok((await hook(page, 'ghost')).drawn);
    assert.ok(await hook(page, 'fkError') < 1e-6, 'the page\u2019s FK equals the server\u2019s link poses');
    // While the arm moves the ghost (the command) leads the measured robot.
    const moving = drive(page, 2500);
    let offset = 0;
    const t0 = Date.now();
    while (Date.now() - t0 < 2400) {
      offset = Math.max(offset, (await hook(page, 'ghost')).offset);
      await new Promise((r) => setTimeout(r, 50));
    }
    await moving;
    // MuJoCo's position servos track within a few 1e-5 rad: the offset is small, but 10× the FK error bound
    assert.ok(offset > 1e-5, `ghost offset while moving ${offset} m`);
    assert.ok(offset < 0.05, `ghost offset while moving ${offset} m (within the tracking bound)`);
    const plots = await hook(page, 'plots');
    assert.ok(plots.track.series.length >= 1 && plots.track.series.length <= 4, JSON.stringify(plots.track));
    assert.ok(plots.track.series.every((x) => x.size > 10));
    assert.deepEqual(plots.track.refs, ['fault bound 50 mrad']);
    await page.screenshot({ path: path.join(artifacts, 'dashboard-mujoco.png') });
    const docs = process.env.CAPSTACK_DOCS_SCREENSHOTS;
    if (docs) await page.screenshot({ path: path.join(docs, 'dashboard-mujoco.jpg'), type: 'jpeg', quality: 75 });
    await page.uncheck('#opt-ghost');
    assert.equal((await hook(page, 'ghost')).drawn, false);
    assert.deepEqual(s.errors, []);
  } finally {
    assert.equal(await s.close(), 0);
  }
});

test('MuJoCo backend: a robot fault shows in the status bar with its cause', { timeout: 60000 }, async () => {
  const doc = JSON.parse(fs.readFileSync(path.join(root, 'models/reemh/scenario.json'), 'utf8'));
  const base = path.join(root, 'models/reemh');
  for (const k of ['urdf', 'capsules', 'srdf']) doc.robot[k] = path.join(base, doc.robot[k]);
  delete doc.perception;
  // Servos of 0.05 N m cannot hold the arms against gravity: the tracking error passes 0.02 rad.
  Object.assign(doc.robot, { backend: 'mujoco', tracking_limit: 0.02, mujoco: { effort: 0.05 } });
  const file = path.join(fs.mkdtempSync(path.join(os.tmpdir(), 'capstack-fault-')), 'scenario.json');
  fs.writeFileSync(file, JSON.stringify(doc));
  const s = await openDashboard({ server: { extra: ['--scenario', file] } });
  try {
    const { page } = s;
    const st = await until(async () => { const x = await hook(page, 'status'); return x.health === 'fault' ? x : null; }, 'the fault', 20000);
    assert.equal(st.fault, 'tracking_error');
    assert.equal(st.robot, 'fault');
    assert.match(await page.textContent('#robot-badge'), /fault: tracking error/);
    assert.match(await page.getAttribute('#robot-badge', 'class'), /robot-fault/);
    // (the joint and value come from the robot_fault event, when the page saw it)
    assert.match(await page.textContent('#status-headline'), /^Robot fault: the robot holds \(tracking error( at \w+ \(\d+\.\d mrad\))?\)\.$/);
    await page.screenshot({ path: path.join(artifacts, 'dashboard-robot-fault.png') });
    const docs = process.env.CAPSTACK_DOCS_SCREENSHOTS;
    if (docs) await page.screenshot({ path: path.join(docs, 'dashboard-robot-fault.jpg'), type: 'jpeg', quality: 75 });
    assert.deepEqual(s.errors, []);
  } finally {
    assert.equal(await s.close(), 0);
  }
});
