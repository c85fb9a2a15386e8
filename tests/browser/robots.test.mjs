// Robots with visual meshes (docs/dashboard.md, "Visual meshes"): the UR5 (COLLADA visuals) and the
// Panda (its visual meshes are not in the shared package: drawn from its STL collision meshes) of
// ../shared/models/example-robot-data load, their meshes are in the scene (meshes and vertices
// counted), the capsule overlay toggles and the choice survives a reload. Skipped when ../shared is
// absent. With CAPSTACK_DOCS_SCREENSHOTS=docs/images also the JPEGs of docs/dashboard.md.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { openDashboard, until, root, artifacts } from './server.mjs';

const ERD = path.resolve(root, '../shared/models/example-robot-data');
const skip = fs.existsSync(ERD) ? false : `${ERD} is absent (../shared test data)`;

// Started as a user would on their own robot: capstack-server --urdf (the scenario capstack-init
// writes, generated in memory: fitted capsules, the SRDF's disabled pairs, no skeleton section).
function urdfServer(urdf, srdf) {
  return ['--urdf', path.join(ERD, 'robots', urdf), '--srdf', path.join(ERD, 'robots', srdf),
    '--package', `example-robot-data=${ERD}`];
}

async function loaded(page) {
  return until(async () => {
    const m = await page.evaluate(() => window.capstack.robotMeshes());
    return m.elements > 0 && m.pending === 0 ? m : null;
  }, 'the visual meshes to load', 30000);
}

async function shoot(page, name) {
  await page.screenshot({ path: path.join(artifacts, `${name}.png`) });
  const docs = process.env.CAPSTACK_DOCS_SCREENSHOTS;
  if (docs) await page.screenshot({ path: path.join(docs, `${name}.jpg`), type: 'jpeg', quality: 75 });
}

test('the UR5: COLLADA visual meshes drawn, capsules as an overlay that toggles and persists', { skip, timeout: 90000 }, async () => {
  const s = await openDashboard({ server: { extra: urdfServer('ur_description/urdf/ur5_robot.urdf', 'ur_description/srdf/ur5.srdf') } });
  try {
    const { page } = s;
    const m = await loaded(page);
    assert.equal(m.failed, 0, JSON.stringify(m));
    assert.equal(m.elements, 7);
    assert.equal(m.fallbackLinks, 0);
    assert.ok(m.solid.meshes >= 7, JSON.stringify(m));
    assert.ok(m.solid.vertices > 20000, `UR5 visual vertices: ${m.solid.vertices}`);
    assert.ok(await page.isVisible('#opt-meshes'));
    const capsules = await page.evaluate(() => window.capstack.capsuleCount());
    assert.ok(capsules >= 7, `capsules ${capsules}`);
    await shoot(page, 'dashboard-ur5');
    await page.uncheck('#opt-capsules');
    assert.equal(await page.evaluate(() => window.capstack.capsuleCount()), 0);
    await shoot(page, 'dashboard-ur5-meshes-only');
    // The choice is kept across a reload; the meshes come back from the server.
    await page.reload({ waitUntil: 'load' });
    await until(() => page.evaluate(() => window.capstack && window.capstack.ready()), 'the dashboard after the reload');
    assert.equal(await page.isChecked('#opt-capsules'), false);
    assert.equal(await page.evaluate(() => window.capstack.capsuleCount()), 0);
    assert.ok((await loaded(page)).solid.meshes >= 7);
    await page.check('#opt-capsules');
    assert.equal(await page.evaluate(() => window.capstack.capsuleCount()), capsules);
    await page.uncheck('#opt-meshes');
    assert.equal((await page.evaluate(() => window.capstack.robotMeshes())).visible, false);
    await page.check('#opt-meshes');
    const stats = await page.evaluate(() => window.capstack.canvasStats());
    assert.ok(stats.nonBg > 0.01 * stats.total, 'the view is drawn');
    assert.ok(await page.evaluate(() => window.capstack.fkError()) < 1e-6, 'the page\u2019s FK equals the server\u2019s link poses');
    assert.deepEqual(s.errors, []);
  } finally {
    assert.equal(await s.close(), 0);
  }
});

test('the Panda: links whose visual meshes are missing are drawn from their collision meshes', { skip, timeout: 90000 }, async () => {
  const s = await openDashboard({ server: { extra: urdfServer('panda_description/urdf/panda.urdf', 'panda_description/srdf/panda.srdf') } });
  try {
    const { page } = s;
    const m = await loaded(page);
    assert.equal(m.failed, 0, JSON.stringify(m));
    assert.equal(m.fallbackLinks, 9, JSON.stringify(m)); // link0..7 and the hand; the fingers' visuals are missing too
    assert.ok(m.solid.meshes >= 9, JSON.stringify(m));
    assert.ok(m.solid.vertices > 3000, `Panda collision-mesh vertices: ${m.solid.vertices}`);
    const note = await page.textContent('#events');
    assert.match(note, /drawn from collision meshes/);
    await shoot(page, 'dashboard-panda');
    assert.deepEqual(s.errors, []);
  } finally {
    assert.equal(await s.close(), 0);
  }
});
