// The heavy dashboard session shared by the perf test, the 10-minute run and the frame-rate
// benchmark: every pair of the bundled robot evaluated and drawn, link frames on, the page holding
// the operator role; gizmo drags and task push/pop as the user would do them.
import { sleep, until } from './server.mjs';

/** Sends commands over a second WebSocket (in the page) one at a time; resolves with the replies. */
export const commands = (page, cmds) => page.evaluate((cmds) => new Promise((resolve, reject) => {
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

/** Fills every object slot, widens every pair's d_i (4 m) so that no pair is culled, waits until
 *  every pair is evaluated and drawn, turns the link frames on and takes the operator role.
 *  The server must allow many commands per second (--max-commands-per-second 5000). */
export async function fullMatrix(page, serverUrl) {
  const model = await (await fetch(new URL('api/model', serverUrl))).json();
  const objects = [];
  for (let k = 0; k < model.object_capacity; k++) {
    const a = (2 * Math.PI * k) / model.object_capacity;
    objects.push({ type: 'set_object', name: `obstacle${k}`, position: [0.9 * Math.cos(a), 0.9 * Math.sin(a), 0.6 + 0.1 * k],
      shape: k % 2 ? { type: 'box', size: [0.1, 0.15, 0.2] } : { type: 'sphere', radius: 0.06 } });
  }
  const acks = await commands(page, [{ type: 'take_operator' }, ...objects]);
  const nameOfSlot = new Map(acks.slice(1).map((a, k) => [a.slot, objects[k].name]));
  const widen = model.pairs.map((p) => ({ type: 'update_pair', a: p.a, b: p.b ?? nameOfSlot.get(p.object_slot), params: { d_i: 4.0 } }));
  await commands(page, [{ type: 'take_operator' }, ...widen, { type: 'release_operator' }]);
  const state = await until(async () => {
    const st = await page.evaluate(() => window.capstack.lastState());
    return st.pairs.length === model.pairs.length ? st : null;
  }, 'every pair evaluated');
  await until(async () => (await page.evaluate(() => window.capstack.pairLineCount())) === model.pairs.length, 'a line per pair');
  await page.check('#opt-frames');
  await page.click('#btn-operator');
  await until(() => page.evaluate(() => window.capstack.role() === 'operator'), 'the operator role');
  return { model, state };
}

/** Drags the left_wrist gizmo by (10 dx, 10 dy) px in ten steps. */
export async function dragTarget(page, dx, dy) {
  const p = await page.evaluate(() => window.capstack.targetScreen('left_wrist'));
  if (!p || !p.visible) return false;
  await page.mouse.move(p.x, p.y);
  await page.mouse.down();
  for (let k = 1; k <= 10; k++) { await page.mouse.move(p.x + dx * k, p.y + dy * k); await sleep(40); }
  await page.mouse.up();
  return true;
}

/** Pushes a position task (its target gets a gizmo) with the stack panel's form, then pops it. */
export async function pushAndPop(page, name) {
  const levels = async () => (await page.evaluate(() => window.capstack.stackNames())).length;
  const n0 = await levels();
  if (await page.isHidden('#push-form')) await page.click('#btn-push-toggle');
  await page.fill('#push-form input[name=name]', name);
  await page.selectOption('#push-form select[name=type]', 'position');
  await page.selectOption('#push-form select[name=link]', 'arm_right_tool_link');
  await page.click('#push-form button[type=submit]');
  await until(async () => (await page.evaluate((t) => window.capstack.targetNames().includes(t), name)), `the gizmo of ${name}`);
  await until(async () => (await levels()) === n0 + 1, `${name} pushed`);
  await page.click('#btn-pop');
  await until(async () => (await levels()) === n0 && !(await page.evaluate((t) => window.capstack.targetNames().includes(t), name)), `${name} popped`);
}

/** JS heap after two forced GCs, DOM nodes and listeners (CDP session of the page). */
export async function heapAfterGc(cdp) {
  await cdp.send('HeapProfiler.collectGarbage');
  await sleep(200);
  await cdp.send('HeapProfiler.collectGarbage');
  const { usedSize } = await cdp.send('Runtime.getHeapUsage');
  const { nodes, jsEventListeners } = await cdp.send('Memory.getDOMCounters');
  return { used: usedSize, nodes, listeners: jsEventListeners };
}
