// Browser test of the skeleton overlay (web/src/skeleton_overlay.js) against the real server: a
// second client in the page streams skeleton frames; the dashboard shows the operator's joints,
// the robot-point → target lines, the gaze ray and the stream's status, and clears them on
// skeleton_clear; the lag report (web/src/skeleton_lag.js) names the elbow at its limit.
//   node --test tests/browser/skeleton.test.mjs
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { openDashboard, until } from './server.mjs';

let session, page, consoleErrors;

before(async () => {
  session = await openDashboard({ readyTimeout: 20000 });
  ({ page, errors: consoleErrors } = session);
});

after(async () => {
  if (session) assert.equal(await session.close(), 0, 'server exits cleanly on SIGTERM');
});

// In the page: a teleop client of its own that takes the role, streams `frames` skeleton frames
// (generic named joints, left arm forward, `override` over them) at 30 Hz, then optionally clears.
function stream(frames, clear, override = {}) {
  return page.evaluate(({ frames, clear, override }) => new Promise((resolve, reject) => {
    const ws = new WebSocket(`ws://${location.host}/ws`);
    let id = 0, acked = 0, expected = 0, allSent = false;
    const send = (type, f = {}) => { expected++; ws.send(JSON.stringify({ type, id: ++id, ...f })); };
    const joints = {
      nose: [0.1, 0, 1.6], left_ear: [0, 0.07, 1.57], right_ear: [0, -0.07, 1.57],
      left_shoulder: [0, 0.2, 1.4], right_shoulder: [0, -0.2, 1.4], left_hip: [0, 0.12, 0.9], right_hip: [0, -0.12, 0.9],
      left_elbow: [0.3, 0.2, 1.4], left_wrist: [0.55, 0.2, 1.4], right_elbow: [0, -0.2, 1.1], right_wrist: [0.05, -0.2, 0.85],
      ...override,
    };
    ws.onopen = async () => {
      send('take_operator');
      const t0 = Date.now() / 1000;
      for (let i = 0; i < frames; i++) {
        send('skeleton_frame', { format: 'joints', stamp: t0 + i / 30, joints });
        await new Promise((r) => setTimeout(r, 33));
      }
      if (clear) send('skeleton_clear');
      send('release_operator');
      allSent = true;
    };
    ws.onmessage = (e) => {
      const m = JSON.parse(e.data);
      if (m.type === 'error') reject(new Error(JSON.stringify(m)));
      if (m.type === 'ack' && ++acked === expected && allSent) { ws.close(); resolve(acked); }
    };
    setTimeout(() => reject(new Error(`only ${acked} acks`)), 20000);
  }), { frames, clear, override });
}

test('a skeleton stream shows the operator, the target lines and the stream status', async () => {
  assert.equal(await page.textContent('#skeleton-status'), 'no stream');
  const done = stream(45, false);
  await until(async () => /joints, live/.test(await page.textContent('#skeleton-status')), 'the skeleton status live');
  // Four robot-point → target lines (elbows, wrists) and the gaze ray (the frame has nose and ears).
  await until(() => page.evaluate(() => window.capstack.skeletonLines() === 5), 'four target lines and the gaze ray');
  await until(async () => /joints · \d+ frames · median lengths/.test(await page.textContent('#skeleton-detail')), 'the stream detail');
  await done;
  const targets = await page.evaluate(() => window.capstack.targetNames());
  assert.ok(targets.includes('skeleton/left_wrist'), `skeleton targets drawn: ${targets}`);
  const s = await page.evaluate(() => window.capstack.lastState());
  assert.ok(s.targets.skeleton.points.left_wrist[0] > 0.4, 'the left wrist target is in front of the robot');
  assert.deepEqual(consoleErrors, []);
});

test('the lag report names the elbow at its flexion limit', async () => {
  // The right forearm folded back (a 175° bend): the robot's elbow stops at 2.3 rad and lags.
  const done = stream(45, false, { right_wrist: [0.02, -0.2, 1.35] });
  await until(async () => /right elbow \d+ cm behind: arm_right_4_joint at its upper limit/.test(await page.textContent('#skeleton-lag')),
    'the lag line for the right elbow');
  await done;
  assert.deepEqual(consoleErrors, []);
});

test('skeleton_clear removes the overlay', async () => {
  await stream(3, true);
  await until(() => page.evaluate(() => window.capstack.skeletonLines() === 0), 'no target lines');
  await until(async () => (await page.textContent('#skeleton-detail')) === '', 'no stream detail');
  assert.equal(await page.textContent('#skeleton-lag'), '', 'no lag report without a stream');
  assert.deepEqual(consoleErrors, []);
});
