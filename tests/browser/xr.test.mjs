// Browser test of the headset mode (web/src/xr.js) against the real server, in headless Chromium
// with an emulated Meta Quest 3: Meta's WebXR emulation runtime (npm `iwer`, a devDependency of
// web/) is injected into the page by this test only. Scripted controller and hand poses drive
// the clutch; the server's state stream shows the targets and the robot.
//   node --test tests/browser/xr.test.mjs
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import crypto from 'node:crypto';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { startServer, launchBrowser, until, sleep, root, artifacts } from './server.mjs';

const MOTION = 0.5; // ?xrMotion: target motion per controller motion
const TASK = 'right_wrist';
let server, browser, page, stateDir;
const errors = [];

// The dashboard's mapping of reference-space motion (y up, −z forward) into the robot's world for
// xrPlace=front: forward → −x, right → +y, up → +z.
const toRobot = ([a, b, c]) => [c * MOTION, a * MOTION, b * MOTION];

before(async () => {
  fs.mkdirSync(artifacts, { recursive: true });
  // Over HTTPS/WSS as a headset on the LAN uses it: the server's self-signed certificate, which
  // Chromium trusts by its public key's hash (as an operator accepts it after comparing).
  stateDir = fs.mkdtempSync(path.join(os.tmpdir(), 'capstack-xr-tls-'));
  server = await startServer({ extra: ['--tls-self-signed', '--state-dir', stateDir] });
  assert.match(server.url, /^https:/);
  const cert = new crypto.X509Certificate(fs.readFileSync(path.join(stateDir, 'tls/cert.pem')));
  const spki = crypto.createHash('sha256').update(cert.publicKey.export({ type: 'spki', format: 'der' })).digest('base64');
  browser = await launchBrowser({ viewport: { width: 1200, height: 800 }, args: [`--ignore-certificate-errors-spki-list=${spki}`] });
  await browser.context.addInitScript({ path: path.join(root, 'web/node_modules/iwer/build/iwer.min.js') });
  await browser.context.addInitScript(() => {
    const device = new window.IWER.XRDevice(window.IWER.metaQuest3);
    device.installRuntime({ forceInstall: true }); // Chromium has a navigator.xr of its own (without a device)
    window.xrDevice = device;
    // iwer reports every controller pose as emulatedPosition (its spaces are "emulated"); a real
    // headset's tracked controllers are not. The test sets the flag per controller: setTracked.
    window.setTracked = (side, on) => {
      const src = device.controllers[side].inputSource;
      for (const space of [src.gripSpace, src.targetRaySpace]) if (space) space[window.IWER.P_SPACE].emulated = !on;
    };
    for (const side of ['left', 'right']) window.setTracked(side, true);
  });
  page = browser.context.pages()[0] || (await browser.context.newPage());
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  await page.goto(`${server.url}?xrMotion=${MOTION}`, { waitUntil: 'load' });
  await until(() => page.evaluate(() => window.capstack && window.capstack.ready()), 'the dashboard to be ready', 30000);
  // A gaze task for the head to drive, pushed by a client of its own before the page takes the role.
  await page.evaluate(() => new Promise((resolve, reject) => {
    const ws = new WebSocket(`wss://${location.host}/ws`);
    const cmds = [{ type: 'take_operator' }, { type: 'push_task', task: { name: 'look', type: 'gaze', link: 'head_2_link' } },
      { type: 'release_operator' }];
    let k = 0;
    const next = () => ws.send(JSON.stringify({ id: k + 1, ...cmds[k] }));
    ws.onopen = next;
    ws.onmessage = (e) => {
      const m = JSON.parse(e.data);
      if (m.type === 'error') reject(new Error(JSON.stringify(m)));
      if (m.type === 'ack' && m.id === k + 1) { if (++k === cmds.length) { ws.close(); resolve(); } else next(); }
    };
  }));
  await until(() => page.evaluate(() => window.capstack.targetNames().includes('look')), 'the gaze target in the page');
});

after(async () => {
  if (browser) await browser.close();
  if (server) assert.equal(await server.stop(), 0, 'server exits cleanly on SIGTERM');
  if (stateDir) fs.rmSync(stateDir, { recursive: true, force: true });
});

const state = () => page.evaluate(() => window.capstack.lastState());
const xr = () => page.evaluate(() => window.capstack.xr());
const target = async () => (await state()).targets[TASK].position;
const setController = (side, p, buttons = {}) => page.evaluate(({ side, p, buttons }) => {
  const c = window.xrDevice.controllers[side];
  c.position.set(p[0], p[1], p[2]);
  for (const [id, v] of Object.entries(buttons)) c.updateButtonValue(id, v);
}, { side, p, buttons });
const near = (a, b, tol) => a.every((v, k) => Math.abs(v - b[k]) <= tol);
const add = (a, b) => a.map((v, k) => v + b[k]);
const sub = (a, b) => a.map((v, k) => v - b[k]);

/** The target once two reads 200 ms apart agree (set_targets in flight have landed). */
async function stableTarget() {
  let a = await target(), b;
  await until(async () => { await sleep(200); b = await target(); const same = near(a, b, 1e-5); a = b; return same; }, 'a steady target', 10000);
  return b;
}

/** The headset's eye buffers as the emulated Quest 3 renders them, into docs/images (docs/xr.md).
 *  (iwer shows the session's canvas over the page: the largest canvas there.) */
async function screenshot(name) {
  const clip = await page.evaluate(() => {
    const r = [...document.querySelectorAll('canvas')].map((c) => c.getBoundingClientRect()).sort((a, b) => b.width * b.height - a.width * a.height)[0];
    return { x: r.x, y: r.y, width: r.width, height: r.height };
  });
  await page.screenshot({ path: path.join(root, 'docs/images', name), clip });
}

async function targetSettles(expected, what, tol = 0.001) {
  let last;
  await until(async () => near(last = await target(), expected, tol), `${what}: expected ${expected}, last ${last}`, 5000);
  return last;
}

test('Enter VR: an immersive session renders the scene; the clutch drives the hand target and the robot follows', async () => {
  await until(() => page.evaluate(() => !document.getElementById('btn-xr').hidden), 'the Enter VR button (immersive-vr offered)');
  assert.ok(await page.evaluate(() => location.protocol === 'https:' && window.isSecureContext), 'the page is served over HTTPS');
  await page.click('#btn-operator');
  await until(async () => (await state()).operator != null, 'the operator role');
  await page.click('#btn-xr');
  await until(async () => (await xr()).presenting, 'the immersive session');
  assert.equal(await page.textContent('#btn-xr'), 'Exit VR');
  await until(async () => (await xr()).grips.length === 2, 'a ball at each tracked controller');

  // Grip closed at P0: the target does not move.
  const t0 = await target();
  const P0 = [0.25, 1.2, -0.4];
  await setController('right', P0);
  await sleep(100);
  await setController('right', P0, { squeeze: 1 });
  await until(async () => (await xr()).hands.right.engaged, 'the right clutch engaged');
  await sleep(150);
  assert.ok(near(await target(), t0, 0.001), 'engaging does not move the target');

  // Controller motion → target motion × scale, in robot axes.
  const D1 = [0.0, 0.05, -0.1];
  await setController('right', add(P0, D1));
  const t1 = await targetSettles(add(t0, toRobot(D1)), 'target after the first motion');
  // The robot follows: the task's current point approaches the moved target.
  await until(async () => {
    const s = (await state()).targets[TASK];
    return Math.hypot(...sub(s.current, s.position)) < 0.02;
  }, 'the robot following the moved target', 8000);

  // Release: the target holds while the controller moves on.
  await setController('right', add(P0, D1), { squeeze: 0 });
  await until(async () => !(await xr()).hands.right.engaged, 'the clutch released');
  await setController('right', [0.6, 1.5, -0.1]);
  await sleep(300);
  assert.ok(near(await target(), t1, 0.001), 'the target holds after the release');

  // Re-engage at another pose: no jump, then delta × scale again.
  const P1 = [0.6, 1.5, -0.1];
  await setController('right', P1, { squeeze: 1 });
  await until(async () => (await xr()).hands.right.engaged, 'the clutch re-engaged');
  await sleep(200);
  assert.ok(near(await target(), t1, 0.001), 're-engaging at another pose does not jump');
  const D2 = [-0.08, -0.04, 0.06];
  await setController('right', add(P1, D2));
  await targetSettles(add(t1, toRobot(D2)), 'target after the motion from the new pose');

  await screenshot('xr-immersive.png');
});

test('tracking loss holds the target; pinch of a tracked hand is a clutch too', async () => {
  // Tracking lost while the grip is held — the pose only estimated (emulatedPosition), then no
  // controller at all — the clutch opens and the target holds although the controller moves.
  // (The previous test left the grip closed: opened at the new pose first, so that moving there
  // does not move the target.)
  const P = [0.3, 1.2, -0.4];
  await setController('right', P, { squeeze: 0 });
  await until(async () => !(await xr()).hands.right.engaged, 'the clutch open');
  await setController('right', P, { squeeze: 1 });
  await until(async () => (await xr()).hands.right.engaged, 'the clutch engaged');
  const held = await stableTarget();
  await page.evaluate(() => window.setTracked('right', false));
  await until(async () => !(await xr()).hands.right.engaged, 'the clutch released on an emulated position');
  await setController('right', add(P, [0.1, 0.1, 0.1]));
  await sleep(300);
  assert.ok(near(await target(), held, 0.001), 'the target holds while the position is emulated');
  await page.evaluate(() => { window.setTracked('right', true); });
  await sleep(300);
  assert.equal((await xr()).hands.right.engaged, false, 'tracked again with the grip still held: open until a new grip');
  await setController('right', add(P, [0.1, 0.1, 0.1]), { squeeze: 0 });
  await sleep(100);
  await setController('right', add(P, [0.1, 0.1, 0.1]), { squeeze: 1 });
  await until(async () => (await xr()).hands.right.engaged, 'a new grip engages');
  await sleep(200);
  assert.ok(near(await target(), held, 0.001), 'regaining tracking does not jump');
  await page.evaluate(() => { window.xrDevice.controllers.right.connected = false; });
  await until(async () => !(await xr()).hands.right.engaged, 'the clutch released when the controller is gone');
  await sleep(300);
  assert.ok(near(await target(), held, 0.001), 'the target holds without a controller');
  await page.evaluate(() => { window.xrDevice.controllers.right.updateButtonValue('squeeze', 0); window.xrDevice.controllers.right.connected = true; });

  // Hands: the pinch engages; the wrist's motion moves the target by delta × scale.
  await page.evaluate(() => { window.xrDevice.primaryInputMode = 'hand'; });
  const H0 = [0.2, 1.3, -0.35];
  await page.evaluate((p) => { const h = window.xrDevice.hands.right; h.position.set(p[0], p[1], p[2]); h.updatePinchValue(0); }, H0);
  await sleep(150);
  await page.evaluate(() => window.xrDevice.hands.right.updatePinchValue(1));
  await until(async () => (await xr()).hands.right.engaged, 'the pinch engaged');
  await sleep(200);
  const h0 = await target();
  assert.ok(near(h0, held, 0.001), 'a pinch does not move the target');
  const D = [0.04, 0.06, -0.05];
  await page.evaluate((p) => window.xrDevice.hands.right.position.set(p[0], p[1], p[2]), add(H0, D));
  await targetSettles(add(h0, toRobot(D)), 'target after the wrist motion');
  await screenshot('xr-hands.png');
  await page.evaluate(() => window.xrDevice.hands.right.updatePinchValue(0));
  await until(async () => !(await xr()).hands.right.engaged, 'the pinch released');
  await page.evaluate(() => { window.xrDevice.primaryInputMode = 'controller'; });
});

test('the trigger is the gripper command: sent on change, rate-limited; an event with the bundled robot', async () => {
  // A second client of the page watches the server's gripper events (the bundled robot has no
  // gripper joints: the command is broadcast for a driver or client to act on).
  await page.evaluate(() => new Promise((resolve, reject) => {
    window.gripperEvents = [];
    const ws = new WebSocket(`wss://${location.host}/ws`);
    ws.onmessage = (e) => {
      const m = JSON.parse(e.data);
      if (m.type === 'hello') { ws.send(JSON.stringify({ type: 'subscribe', state: false })); resolve(); }
      if (m.type === 'event' && m.event === 'gripper') window.gripperEvents.push(m);
    };
    ws.onerror = () => reject(new Error('the watcher could not connect'));
    window.gripperWatcher = ws;
  }));
  const events = () => page.evaluate(() => window.gripperEvents);
  const sent = async (side) => (await xr()).hands[side].gripperCommands;
  assert.equal(await sent('right'), 0, 'no gripper command before the trigger moved (the value at rest is the baseline)');
  const P = [0.3, 1.2, -0.4];
  await setController('right', P, { trigger: 0.6 });
  await until(async () => (await events()).length === 1, 'the gripper event of the pulled trigger');
  let e = (await events())[0];
  assert.deepEqual([e.task, e.value, e.joints], [TASK, 0.6, {}]);
  await sleep(300);
  assert.equal((await events()).length, 1, 'a held trigger sends nothing more');
  assert.equal(await sent('right'), 1);

  // A fast sweep to fully pulled: at most one command per 50 ms, and the last value goes out.
  const t0 = Date.now();
  for (let k = 1; k <= 20; k++) {
    await setController('right', P, { trigger: 0.6 + 0.02 * k });
    await sleep(10);
  }
  await until(async () => (await events()).at(-1).value === 1, 'the fully pulled trigger sent');
  const sweepMs = Date.now() - t0, commands = (await sent('right')) - 1;
  assert.ok(commands >= 2 && commands <= Math.ceil(sweepMs / 50) + 1, `${commands} commands in ${sweepMs} ms`);
  assert.equal((await events()).length, commands + 1, 'one event per command');

  // Both triggers fully pulled (both hands closing) is no e-stop.
  await setController('left', [-0.3, 1.2, -0.4], { trigger: 1 });
  await until(async () => (await events()).some((x) => x.task === 'left_wrist' && x.value === 1), 'the left gripper event');
  await sleep(300);
  assert.equal((await state()).estop, false, 'both triggers pulled: grippers, not the e-stop');
  await setController('left', [-0.3, 1.2, -0.4], { trigger: 0 });
  await setController('right', P, { trigger: 0 });
  await until(async () => {
    const ev = await events(), last = (task) => ev.filter((x) => x.task === task).at(-1).value;
    return last(TASK) === 0 && last('left_wrist') === 0;
  }, 'both grippers opened');
  await page.evaluate(() => window.gripperWatcher.close());
});

test('the head drives the gaze task (thumbstick toggle); blur drops the head gaze and every clutch', async () => {
  const gaze = async () => (await state()).targets.look.point;
  const click = async () => {
    await page.evaluate(() => window.xrDevice.controllers.left.updateButtonValue('thumbstick', 1));
    await sleep(150);
    await page.evaluate(() => window.xrDevice.controllers.left.updateButtonValue('thumbstick', 0));
  };
  const H = [0, 1.6, 0];
  await page.evaluate((p) => window.xrDevice.position.set(p[0], p[1], p[2]), H);
  await click();
  await until(async () => (await xr()).gaze, 'the head gaze on');
  let g0;
  await until(async () => { const x = await xr(); return x.gazePoint && near(g0 = await gaze(), x.gazePoint, 0.001); }, 'the gaze target at the sent point');
  const D = [0.1, -0.2, 0.3];
  await page.evaluate((p) => window.xrDevice.position.set(p[0], p[1], p[2]), add(H, D));
  const want = add(g0, toRobot(D).map((v) => v / MOTION)); // the view's mapping (no motion scale)
  let last;
  await until(async () => near(last = await gaze(), want, 0.001), `the gaze point moved with the head: ${last} vs ${want}`, 5000);

  // Blur (the headset taken off): head gaze off, the engaged clutch released, the targets hold.
  const P = [0.3, 1.2, -0.4];
  await setController('right', P, { squeeze: 1 });
  await until(async () => (await xr()).hands.right.engaged, 'the clutch engaged');
  await sleep(150);
  const held = await target();
  await page.evaluate(() => window.dispatchEvent(new Event('blur')));
  await until(async () => { const x = await xr(); return !x.gaze && !x.hands.right.engaged; }, 'gaze and clutch dropped on blur');
  await page.evaluate((p) => window.xrDevice.position.set(p[0], p[1], p[2]), H);
  await setController('right', add(P, [0.1, 0, 0]), { squeeze: 0 });
  await sleep(300);
  assert.ok(near(await target(), held, 0.001), 'the hand target holds after blur');
  assert.ok(near(await gaze(), want, 0.001), 'the gaze target holds after blur');
});

test('latency: controller pose change → state frame with the moved target', async () => {
  const P = [0.3, 1.2, -0.4];
  await setController('right', P, { squeeze: 1 });
  await until(async () => (await xr()).hands.right.engaged, 'the clutch engaged');
  await sleep(200);
  const samples = await page.evaluate(async ({ P, n }) => {
    const c = window.xrDevice.controllers.right, out = [];
    const pos = () => window.capstack.lastState().targets.right_wrist.position;
    for (let k = 1; k <= n; k++) {
      const before = pos();
      await new Promise((r) => setTimeout(r, 30 + Math.random() * 40)); // not in phase with the send period
      const t0 = performance.now();
      c.position.set(P[0], P[1] + 0.01 * (k % 2 ? 1 : 0), P[2]);
      await new Promise((resolve) => {
        const poll = () => {
          const p = pos();
          if (Math.abs(p[2] - before[2]) > 0.002) { out.push(performance.now() - t0); resolve(); } else setTimeout(poll, 1);
        };
        poll();
      });
    }
    return out;
  }, { P, n: 30 });
  samples.sort((a, b) => a - b);
  const median = samples[Math.floor(samples.length / 2)], p95 = samples[Math.floor(samples.length * 0.95)];
  console.log(`XR latency, controller pose → state frame with the moved target: median ${median.toFixed(1)} ms, p95 ${p95.toFixed(1)} ms (n=${samples.length})`);
  fs.writeFileSync(path.join(artifacts, 'xr-latency.json'), JSON.stringify({ median, p95, samples }));
  assert.ok(median < 200, `median latency ${median} ms`);
  await setController('right', P, { squeeze: 0 });
  await until(async () => !(await xr()).hands.right.engaged, 'the clutch released');
});

test('haptics rise near the pair limit; A + X engage the e-stop within a stream frame', async () => {
  // Spy on the right controller's actuator, then drive the right hand towards the left one.
  await until(() => page.evaluate(() => !!window.capstack.xrActuator('right')), 'the right controller back in the session');
  await page.evaluate(() => {
    window.pulses = [];
    const act = window.capstack.xrActuator('right');
    // Each pulse with the pairs of the state frame it was computed from (the page's latest).
    act.pulse = (v, ms) => { window.pulses.push({ v, ms, pairs: window.capstack.lastState().pairs }); return Promise.resolve(true); };
  });
  const s = await state();
  const right = s.targets[TASK].position, left = s.targets.left_wrist.position;
  const P = [0.2, 1.2, -0.4];
  await setController('right', P, { squeeze: 1 });
  await until(async () => (await xr()).hands.right.engaged, 'the clutch engaged');
  const goal = sub(left, right); // robot-frame motion wanted → controller motion
  const D = [goal[1] / MOTION, goal[2] / MOTION, goal[0] / MOTION];
  for (let k = 1; k <= 10; k++) {
    await setController('right', add(P, D.map((v) => (v * k) / 10)));
    await sleep(80);
  }
  await until(() => page.evaluate(() => window.pulses.length > 0), 'a haptic pulse as the arms near each other', 8000);
  const pulses = await page.evaluate(() => window.pulses);
  // Each pulse: a pair with a right-arm capsule inside its d_i, the strength rising linearly from
  // 0 at d_i to 1 at d_s for the nearest such pair.
  const pairs = new Map((await page.evaluate(() => fetch('/api/model').then((r) => r.json()))).pairs.map((p) => [p.index, p]));
  for (const { v, ms, pairs: sp } of pulses) {
    let want = 0;
    for (const x of sp) {
      const p = pairs.get(x.i);
      if (!p || !(`${p.a}`.includes('right') || `${p.b ?? ''}`.includes('right'))) continue;
      want = Math.max(want, Math.min(1, (p.d_i - x.d) / (p.d_i - p.d_s)));
    }
    assert.ok(want > 0, 'a pulse only while a right-arm pair is inside its d_i');
    assert.ok(Math.abs(v - want) < 1e-9 && v <= 1 && ms > 0, `pulse ${v}, expected ${want}`);
  }
  const dmin = Math.min(...(await state()).pairs.map((p) => p.d));
  assert.ok(dmin < 0.2, `a pair is near: ${dmin}`);

  // E-stop: A and X pressed together; the state stream reports it within about one frame.
  await setController('right', add(P, D), { squeeze: 0 });
  // The page's WebSocket is spied on from the moment the estop command leaves: the server's
  // estop event says at which control time it was applied, and the first state frame with estop
  // must come within one stream period of that. (The time the command takes to reach the server
  // on this loaded machine is reported, not asserted.)
  const r = await page.evaluate(() => new Promise((resolve, reject) => {
    const send = WebSocket.prototype.send;
    const t0 = performance.now();
    WebSocket.prototype.send = function (data) {
      if (typeof data === 'string' && data.includes('"type":"estop"')) {
        const sent = performance.now(), sentUnix = (performance.timeOrigin + sent) / 1000;
        let applied = null;
        this.addEventListener('message', (e) => {
          if (typeof e.data !== 'string') return;
          const m = JSON.parse(e.data);
          if (m.type === 'event' && m.event === 'estop') applied = m.time;
          if (m.type !== 'state' || !m.estop || applied == null) return;
          resolve({ gestureMs: sent - t0, appliedToFrameMs: (m.time - applied) * 1000, sentToFrameMs: (m.stamp - sentUnix) * 1000,
            pageMs: performance.now() - sent });
        });
        WebSocket.prototype.send = send;
      }
      return send.call(this, data);
    };
    window.xrDevice.controllers.left.updateButtonValue('x-button', 1);
    window.xrDevice.controllers.right.updateButtonValue('a-button', 1);
    setTimeout(() => reject(new Error('no estop in the state within 5 s')), 5000);
  }));
  console.log(`XR e-stop: gesture → command sent ${r.gestureMs.toFixed(1)} ms; applied → state frame with estop ` +
    `${r.appliedToFrameMs.toFixed(1)} ms (control time); sent → that frame's tick ${r.sentToFrameMs.toFixed(1)} ms; → in the page ${r.pageMs.toFixed(1)} ms`);
  const streamPeriodMs = 1000 / (await page.evaluate(() => fetch('/api/model').then((x) => x.json()).then((m) => m.stream_rate)));
  assert.ok(r.appliedToFrameMs <= streamPeriodMs + 4, // + two ticks at 500 Hz
    `estop in the state within one stream frame of being applied: ${r.appliedToFrameMs} ms`);
  assert.ok((await state()).estop);
  await page.evaluate(() => { window.xrDevice.controllers.left.updateButtonValue('x-button', 0); window.xrDevice.controllers.right.updateButtonValue('a-button', 0); });
});

// Quaternions {x, y, z, w} as arrays.
const qmul = (a, b) => [a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1], a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
  a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3], a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2]];
const qinv = (q) => [-q[0], -q[1], -q[2], q[3]];
const axisAngle = (axis, angle) => {
  const n = Math.hypot(...axis), s = Math.sin(angle / 2) / n;
  return [axis[0] * s, axis[1] * s, axis[2] * s, Math.cos(angle / 2)];
};
const qangle = (a, b) => 2 * Math.acos(Math.min(1, Math.abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])));

test('a pose task: rotating the controller with the grip held rotates the hand target by the same relative rotation', async () => {
  // The e-stop is released on the desktop page, its Release button (never from the headset).
  // The button is the operator's and enabled by the state frame that reports the e-stop: click it
  // once it is (a click on a disabled button does nothing); if the page's lease lapsed meanwhile
  // (a slow machine), the page takes the role back first, as an operator on the desktop would.
  await until(async () => {
    if (!(await state()).estop) return true;
    await page.evaluate(() => {
      const b = document.getElementById('btn-release'), op = document.getElementById('btn-operator');
      if (!b.disabled) b.click();
      else if (op.title.startsWith('Take')) op.click();
    });
    return false;
  }, 'the e-stop released from the desktop page', 30000, 200);
  // The right wrist's position task replaced by a pose task at its level, by a client of its own
  // while the page gives the role back.
  const model = await page.evaluate(() => fetch('/api/model').then((r) => r.json()));
  const level = model.stack.findIndex((l) => l.some((t) => t.name === TASK));
  await page.evaluate(() => document.getElementById('btn-operator').click());
  await until(async () => (await state()).operator == null, 'the role given back');
  const version = await page.evaluate(() => window.capstack.modelVersion());
  await page.evaluate((level) => new Promise((resolve, reject) => {
    const ws = new WebSocket(`wss://${location.host}/ws`);
    const cmds = [{ type: 'take_operator' }, { type: 'remove_task', name: 'right_wrist' },
      { type: 'insert_task', level, task: { name: 'right_wrist', type: 'pose', link: 'arm_right_tool_link', gain: 10, damping: 0.05 } },
      { type: 'release_operator' }];
    let k = 0;
    const next = () => ws.send(JSON.stringify({ id: k + 1, ...cmds[k] }));
    ws.onopen = next;
    ws.onmessage = (e) => {
      const m = JSON.parse(e.data);
      if (m.type === 'error') reject(new Error(JSON.stringify(m)));
      if (m.type === 'ack' && m.id === k + 1) { if (++k === cmds.length) { ws.close(); resolve(); } else next(); }
    };
  }), level);
  await until(async () => (await page.evaluate(() => window.capstack.modelVersion())) > version && (await state()).targets[TASK].orientation,
    'the pose task in the page');
  await page.evaluate(() => document.getElementById('btn-operator').click());
  await until(async () => (await page.evaluate(() => window.capstack.role())) === 'operator', 'the operator role again');

  const P = [0.3, 1.2, -0.4], q0 = axisAngle([0.2, 1, 0.1], 0.3);
  const setPose = (q, buttons) => page.evaluate(({ P, q, buttons }) => {
    const c = window.xrDevice.controllers.right;
    c.position.set(P[0], P[1], P[2]);
    c.quaternion.set(q[0], q[1], q[2], q[3]);
    for (const [id, v] of Object.entries(buttons)) c.updateButtonValue(id, v);
  }, { P, q, buttons });
  await setPose(q0, {});
  await sleep(100);
  await setPose(q0, { squeeze: 1 });
  await until(async () => (await xr()).hands.right.engaged, 'the clutch engaged');
  await sleep(200);
  const o0 = (await state()).targets[TASK].orientation;
  // A rotation of the controller in the reference space (applied on the left: about fixed axes).
  const axis = [0.3, 0.8, 0.5], angle = 0.4;
  await setPose(qmul(axisAngle(axis, angle), q0), {});
  // The same rotation about the same axis expressed in the robot's axes (xrPlace=front), applied
  // to the held orientation; the motion scale does not scale rotations.
  const want = qmul(axisAngle(toRobot(axis).map((v) => v / MOTION), angle), o0);
  let o1;
  await until(async () => { o1 = (await state()).targets[TASK].orientation; return qangle(o1, want) < 1e-3; },
    `the target rotated by the controller's rotation: ${o1} vs ${want}`, 5000);
  assert.ok(Math.abs(qangle(o1, o0) - angle) < 1e-3, `the relative rotation ${qangle(o1, o0)} rad, not ${angle}`);
  // Release: the orientation holds while the controller turns on.
  await setPose(qmul(axisAngle(axis, angle), q0), { squeeze: 0 });
  await until(async () => !(await xr()).hands.right.engaged, 'the clutch released');
  await setPose(q0, {});
  await sleep(300);
  assert.ok(qangle((await state()).targets[TASK].orientation, o1) < 1e-3, 'the orientation holds after the release');
  assert.deepEqual(errors, [], 'no console errors');
});
