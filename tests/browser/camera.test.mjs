// Browser test of the dashboard's camera view (web/src/camera_view.js) against the real server:
// a frame rendered by capstack-tag-sequence is posted to /api/cameras/front/image; the Sensors
// panel's canvas shows it with the detected tag outlined.
//   node --test tests/browser/camera.test.mjs   (needs build/release/bin/capstack-tag-sequence too)
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { openDashboard, until, root } from './server.mjs';

let session, server, page, dir, consoleErrors;

before(async () => {
  const tool = process.env.CAPSTACK_TAG_SEQUENCE || path.join(root, 'build/release/bin/capstack-tag-sequence');
  dir = fs.mkdtempSync(path.join(os.tmpdir(), 'capstack-camera-'));
  const r = spawnSync(tool, ['--scenario', path.join(root, 'models/reemh/scenario.json'), '--camera', 'front', '--out', dir, '--frames', '2']);
  assert.equal(r.status, 0, `capstack-tag-sequence: ${r.stderr}`);
  session = await openDashboard();
  ({ server, page, errors: consoleErrors } = session);
});

after(async () => {
  if (session) await session.close();
  if (dir) fs.rmSync(dir, { recursive: true, force: true });
});

test('a posted camera frame is shown with its detected tag outlined', async () => {
  await page.evaluate(() => { document.getElementById('panel-sensors').open = true; });
  const png = fs.readFileSync(path.join(dir, 'frames/frame_00000.png'));
  const res = await fetch(new URL('/api/cameras/front/image', server.url), { method: 'POST', body: png, headers: { 'Content-Type': 'image/png' } });
  assert.equal(res.status, 202);
  const stats = await until(async () => {
    const s = await page.evaluate(() => window.capstackCamera.stats());
    return s.drawn > 0 && s.tags === 1 ? s : null;
  }, 'the camera view to draw the frame', 20000);
  assert.equal(stats.camera, 'front');
  assert.deepEqual([stats.width, stats.height], [640, 480]);
  assert.match(await page.textContent('#camera-status'), /front 640×480 px, frame 1, 1 tag/);
  // The Sensors header agrees with the camera view (it said "no stream" while images arrived).
  assert.equal(await page.textContent('#sensor-summary'), 'camera live');
  // The tag's outline is drawn in the obstacle colour (#ff6b6b) along its detected edge.
  const corner = await page.evaluate(async () => {
    const s = await (await fetch('/api/state')).json();
    return s.perception.cameras[0].tags[0].corners;
  });
  const hit = await page.evaluate(([c]) => {
    const ctx = document.getElementById('camera').getContext('2d');
    const x = Math.round((c[0][0] + c[1][0]) / 2), y = Math.round((c[0][1] + c[1][1]) / 2);
    const d = ctx.getImageData(x - 2, y - 2, 5, 5).data;
    for (let i = 0; i < d.length; i += 4) if (d[i] > 200 && d[i + 1] < 140 && d[i + 2] < 140) return true;
    return false;
  }, [corner]);
  assert.ok(hit, 'a red outline pixel on the tag edge');
  assert.deepEqual(consoleErrors, []);
});
