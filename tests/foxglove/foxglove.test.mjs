// capstack-server as a Foxglove WebSocket server, driven by Foxglove's own client library
// (@foxglove/ws-protocol's FoxgloveClient over the `ws` package; Node 18 has no global WebSocket).
//   tests/foxglove/prepare.sh && node --test tests/foxglove/foxglove.test.mjs     (scripts/test.sh runs it after ctest)
// Needs build/release/bin/capstack-server (or CAPSTACK_SERVER). docs/foxglove.md describes the channels.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import http from 'node:http';
import WebSocket from 'ws';
import foxglove from '@foxglove/ws-protocol';
import { startServer } from '../browser/server.mjs';

const { FoxgloveClient } = foxglove;
const TOKEN = 'foxglove-test-token';
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const decoder = new TextDecoder();

let server, model;

function getJson(path) {
  return new Promise((resolve, reject) => {
    http.get({ host: '127.0.0.1', port: server.port, path }, (res) => {
      let body = '';
      res.on('data', (d) => { body += d; });
      res.on('end', () => { try { resolve(JSON.parse(body)); } catch (e) { reject(new Error(`${path}: ${e.message}: ${body.slice(0, 200)}`)); } });
    }).on('error', reject);
  });
}
function getText(path) {
  return new Promise((resolve, reject) => {
    http.get({ host: '127.0.0.1', port: server.port, path }, (res) => {
      let body = '';
      res.on('data', (d) => { body += d; });
      res.on('end', () => resolve(body));
    }).on('error', reject);
  });
}

async function until(fn, what, timeout = 15000) {
  const t0 = Date.now();
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() - t0 > timeout) throw new Error(`timed out waiting for ${what}`);
    await sleep(20);
  }
}

// The JSON-schema subset viewers turn into message definitions: one string type per node.
const TYPES = new Set(['object', 'array', 'string', 'number', 'integer', 'boolean']);
function checkSchema(schema, path) {
  assert.ok(TYPES.has(schema.type), `${path}: type ${JSON.stringify(schema.type)}`);
  if (schema.type === 'array') checkSchema(schema.items, `${path}[]`);
  if (schema.type === 'object') {
    for (const [k, v] of Object.entries(schema.properties || {})) checkSchema(v, `${path}.${k}`);
    for (const r of schema.required || []) assert.ok(schema.properties[r], `${path}: required ${r} is a property`);
    if (schema.additionalProperties) checkSchema(schema.additionalProperties, `${path}.*`);
  }
}
/** The message has exactly the advertised shape: required fields, types, no undeclared fields. */
function conforms(schema, value, path) {
  switch (schema.type) {
    case 'object': {
      assert.ok(value !== null && typeof value === 'object' && !Array.isArray(value), `${path}: an object`);
      for (const r of schema.required || []) assert.ok(r in value, `${path}.${r} present`);
      for (const [k, v] of Object.entries(value)) {
        const sub = (schema.properties || {})[k] || schema.additionalProperties;
        assert.ok(sub, `${path}.${k} is declared in the schema`);
        conforms(sub, v, `${path}.${k}`);
      }
      break;
    }
    case 'array':
      assert.ok(Array.isArray(value), `${path}: an array`);
      value.forEach((v, i) => conforms(schema.items, v, `${path}[${i}]`));
      break;
    case 'integer': assert.ok(Number.isInteger(value), `${path}: integer, got ${value}`); break;
    case 'number': assert.equal(typeof value, 'number', `${path}: number`); break;
    default: assert.equal(typeof value, schema.type, `${path}: ${schema.type}`);
  }
  if (schema.enum) assert.ok(schema.enum.includes(value), `${path}: ${value} in ${schema.enum}`);
}

/** A FoxgloveClient with what it received: server info, channels, statuses, latest message per topic. */
class Viewer {
  constructor(subprotocols = [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) {
    this.ws = new WebSocket(`ws://127.0.0.1:${server.port}/ws`, subprotocols);
    this.client = new FoxgloveClient({ ws: this.ws });
    this.info = null;
    this.channels = new Map();  // topic → channel
    this.subscriptions = new Map();  // subscription id → topic
    this.latest = new Map();  // topic → {message, timestamp}
    this.counts = new Map();
    this.statuses = [];
    this.events = [];  // every /capstack/events message
    this.unadvertised = [];
    this.errors = [];
    this.closed = false;
    this.client.on('serverInfo', (i) => { this.info = i; });
    this.client.on('advertise', (chs) => { for (const c of chs) this.channels.set(c.topic, c); });
    this.client.on('unadvertise', (ids) => { this.unadvertised.push(...ids); });
    this.client.on('status', (s) => { this.statuses.push(s); });
    this.client.on('error', (e) => { this.errors.push(e); });
    this.client.on('close', () => { this.closed = true; });
    this.client.on('message', ({ subscriptionId, timestamp, data }) => {
      const topic = this.subscriptions.get(subscriptionId);
      const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
      this.latest.set(topic, { message: JSON.parse(decoder.decode(bytes)), timestamp });
      this.counts.set(topic, (this.counts.get(topic) || 0) + 1);
      if (topic === '/capstack/events') this.events.push(this.latest.get(topic).message);
    });
  }
  async ready() {
    await until(() => this.info && this.channels.size > 0, 'serverInfo and advertise');
    return this;
  }
  subscribe(topic) {
    const channel = this.channels.get(topic);
    assert.ok(channel, `channel ${topic} advertised`);
    const id = this.client.subscribe(channel.id);
    this.subscriptions.set(id, topic);
    return id;
  }
  async next(topic, pred = () => true, what = topic) {
    const seen = this.counts.get(topic) || 0;
    return until(() => {
      const l = this.latest.get(topic);
      return (this.counts.get(topic) || 0) > seen && l && pred(l.message) ? l.message : null;
    }, what);
  }
  advertise(topic, schemaName = 'capstack.Command') {
    return this.client.advertise({ topic, encoding: 'json', schemaName });
  }
  publish(channelId, message) {
    this.client.sendMessage(channelId, new TextEncoder().encode(JSON.stringify(message)));
  }
  /** Waits for a status message matching pred, among those after the first `from`. */
  async status(pred, what, timeout = 15000, from = 0) {
    return until(() => this.statuses.slice(from).find(pred), what, timeout);
  }
  close() { this.client.close(); }
}

before(async () => {
  server = await startServer({ extra: ['--token', TOKEN] });
  model = await getJson('/api/model');
});

after(async () => {
  if (server) {
    const code = await server.stop();
    if (process.env.CAPSTACK_TEST_VERBOSE) console.log(server.log());
    assert.equal(code, 0, 'server exits cleanly on SIGTERM');
  }
});

test('both subprotocol names are accepted and answered; without one the native protocol speaks', async () => {
  for (const [offered, chosen] of [[['foxglove.websocket.v1'], 'foxglove.websocket.v1'], [['foxglove.sdk.v1'], 'foxglove.sdk.v1'],
    [['foxglove.sdk.v1', 'foxglove.websocket.v1'], 'foxglove.sdk.v1'], [['x.unknown', 'foxglove.websocket.v1'], 'foxglove.websocket.v1']]) {
    const v = await new Viewer(offered).ready();
    assert.equal(v.ws.protocol, chosen, `offered ${offered}`);
    assert.equal(v.info.op, 'serverInfo');
    assert.ok(v.info.capabilities.includes('clientPublish'));
    assert.deepEqual(v.info.supportedEncodings, ['json']);
    assert.equal(typeof v.info.sessionId, 'string');
    assert.equal(v.info.metadata.subprotocol, chosen);
    assert.equal(v.info.metadata.token_required, 'true');
    v.close();
  }
  // Only unknown subprotocols: the native protocol, which answers none (a browser would then fail).
  const unknown = new WebSocket(`ws://127.0.0.1:${server.port}/ws`, ['x.unknown']);
  const failure = await new Promise((resolve) => { unknown.once('error', resolve); unknown.once('open', () => resolve(null)); });
  assert.match(String(failure && failure.message), /no subprotocol/i);
  const native = new WebSocket(`ws://127.0.0.1:${server.port}/ws`);
  const hello = await new Promise((resolve, reject) => {
    native.once('message', (d) => resolve(JSON.parse(d.toString())));
    native.once('error', reject);
  });
  assert.equal(native.protocol, '');
  assert.equal(hello.type, 'hello');
  native.close();
});

test('channels are advertised with JSON encoding and parseable JSON schemas', async () => {
  const v = await new Viewer().ready();
  const expected = {
    '/capstack/scene': 'foxglove.SceneUpdate', '/tf': 'foxglove.FrameTransforms', '/capstack/distances': 'capstack.Distances',
    '/capstack/tasks': 'capstack.Tasks', '/capstack/timing': 'capstack.Timing', '/capstack/robot': 'capstack.Robot',
    '/capstack/joints': 'capstack.Joints', '/capstack/events': 'foxglove.Log',
  };
  assert.deepEqual([...v.channels.keys()].sort(), Object.keys(expected).sort());
  const ids = new Set();
  for (const [topic, c] of v.channels) {
    assert.equal(c.schemaName, expected[topic], topic);
    assert.equal(c.encoding, 'json');
    assert.equal(c.schemaEncoding, 'jsonschema');
    const schema = JSON.parse(c.schema);
    assert.equal(schema.type, 'object', `${topic} schema is an object schema`);
    checkSchema(schema, topic);
    ids.add(c.id);
  }
  assert.equal(ids.size, v.channels.size, 'channel ids are unique');
  const scene = JSON.parse(v.channels.get('/capstack/scene').schema);
  assert.ok(scene.properties.entities.items.properties.cylinders, 'SceneUpdate schema describes cylinders');
  v.close();
});

test('SceneUpdate: every capsule of /api/model as a cylinder plus two spheres; pair lines coloured by distance', async () => {
  const v = await new Viewer().ready();
  v.subscribe('/capstack/scene');
  v.subscribe('/capstack/distances');
  const scene = await v.next('/capstack/scene', (m) => m.entities.length > 0);
  const { message: distances } = await until(() => v.latest.get('/capstack/distances'), 'distances');
  conforms(JSON.parse(v.channels.get('/capstack/scene').schema), scene, 'scene');
  conforms(JSON.parse(v.channels.get('/capstack/distances').schema), distances, 'distances');
  assert.deepEqual(scene.deletions.map((d) => d.type), [1], 'each update replaces the whole scene');
  const byId = new Map(scene.entities.map((e) => [e.id, e]));
  const root = model.links.find((l) => l.parent === null).name;
  assert.equal(model.capsules.length > 0, true);
  for (const c of model.capsules) {
    const e = byId.get(`capsule/${c.name}`);
    assert.ok(e, `capsule ${c.name} in the scene`);
    assert.equal(e.frame_id, root);
    assert.equal(e.cylinders.length, 1, `${c.name}: one cylinder`);
    assert.equal(e.spheres.length, 2, `${c.name}: two spheres`);
    const length = Math.hypot(c.b[0] - c.a[0], c.b[1] - c.a[1], c.b[2] - c.a[2]);
    const cyl = e.cylinders[0];
    assert.ok(Math.abs(cyl.size.x - 2 * c.radius) < 1e-5 && Math.abs(cyl.size.y - 2 * c.radius) < 1e-5, `${c.name}: cylinder diameter`);
    assert.ok(Math.abs(cyl.size.z - length) < 1e-4, `${c.name}: cylinder length ${cyl.size.z} vs ${length}`);
    const [s0, s1] = e.spheres;
    for (const s of e.spheres) assert.ok(Math.abs(s.size.x - 2 * c.radius) < 1e-5, `${c.name}: sphere diameter`);
    // The spheres sit at the segment's ends, the cylinder in the middle.
    const gap = Math.hypot(s1.pose.position.x - s0.pose.position.x, s1.pose.position.y - s0.pose.position.y, s1.pose.position.z - s0.pose.position.z);
    assert.ok(Math.abs(gap - length) < 1e-4, `${c.name}: sphere centres ${gap} apart, length ${length}`);
    const mid = ['x', 'y', 'z'].map((k) => (s0.pose.position[k] + s1.pose.position[k]) / 2);
    assert.ok(Math.hypot(mid[0] - cyl.pose.position.x, mid[1] - cyl.pose.position.y, mid[2] - cyl.pose.position.z) < 1e-4);
    assert.ok(e.metadata.some((m) => m.key === 'link' && m.value === c.link), `${c.name}: link metadata`);
  }
  assert.equal([...byId.keys()].filter((id) => id.startsWith('capsule/')).length, model.capsules.length, 'no extra capsules');

  const pairLines = scene.entities.filter((e) => e.id.startsWith('pair/'));
  assert.ok(pairLines.length > 0, 'closest-point lines of the evaluated pairs');
  const pairParams = new Map(model.pairs.map((p) => [p.name, p]));
  for (const e of pairLines) {
    const p = pairParams.get(e.id.slice(5));
    assert.ok(p, `${e.id} names a pair of /api/model`);
    const [a, b] = e.lines[0].points;
    const d = Number(e.metadata.find((m) => m.key === 'distance').value);
    assert.ok(Math.abs(Math.hypot(b.x - a.x, b.y - a.y, b.z - a.z) - d) < 1e-4, `${e.id}: line length is the distance`);
    const { r, g } = e.lines[0].color;
    if (d >= p.d_i) assert.ok(g > r, `${e.id}: d=${d} ≥ d_i is green`);
    if (d <= p.d_s) assert.ok(r > g, `${e.id}: d=${d} ≤ d_s is red`);
  }
  assert.ok(distances.pairs.length > 0 && typeof distances.min_distance === 'number', 'distances channel');
  const min = Math.min(...distances.pairs.map((p) => p.distance));
  assert.ok(Math.abs(distances.min_distance - min) < 1e-9);
  const targets = scene.entities.filter((e) => e.id.startsWith('target/'));
  assert.ok(targets.length > 0, 'task targets in the scene');
  v.close();
});

test('FrameTransforms for every link; plot channels carry numbers', async () => {
  const v = await new Viewer().ready();
  for (const t of ['/tf', '/capstack/tasks', '/capstack/timing', '/capstack/robot', '/capstack/joints']) v.subscribe(t);
  const tf = await v.next('/tf');
  const children = new Map(tf.transforms.map((t) => [t.child_frame_id, t]));
  for (const l of model.links.filter((x) => x.parent !== null)) {
    const t = children.get(l.name);
    assert.ok(t, `transform to ${l.name}`);
    assert.equal(t.parent_frame_id, l.parent);
    const q = t.rotation;
    assert.ok(Math.abs(Math.hypot(q.x, q.y, q.z, q.w) - 1) < 1e-4, `${l.name}: unit quaternion`);
  }
  const tasks = await v.next('/capstack/tasks');
  for (const level of model.stack) for (const task of level) assert.equal(typeof tasks.errors[task.name], 'number', `error of ${task.name}`);
  assert.equal(tasks.levels.length, model.stack.length);
  const timing = await v.next('/capstack/timing');
  for (const k of ['kinematics', 'distances', 'assembly', 'solve', 'total', 'jitter']) assert.equal(typeof timing[k], 'number', k);
  const joints = await v.next('/capstack/joints');
  assert.deepEqual(joints.name, model.joints.map((j) => j.name));
  assert.equal(joints.position.length, model.joints.length);
  const robot = await v.next('/capstack/robot');
  assert.equal(robot.estop, false);
  for (const [topic, { message }] of v.latest) conforms(JSON.parse(v.channels.get(topic).schema), message, topic);
  assert.equal(v.latest.get('/tf').timestamp > 0n, true, 'message data carries a receive time');
  v.close();
});

test('unsubscribe stops a channel; bad subscriptions and ops get an error status', async () => {
  const v = await new Viewer().ready();
  const id = v.subscribe('/capstack/timing');
  await v.next('/capstack/timing');
  v.client.unsubscribe(id);
  await sleep(300);
  const count = v.counts.get('/capstack/timing');
  await sleep(500);
  assert.equal(v.counts.get('/capstack/timing'), count, 'no messages after unsubscribe');
  v.ws.send(JSON.stringify({ op: 'subscribe', subscriptions: [{ id: 7, channelId: 999 }] }));
  await v.status((s) => s.level === 2 && /no channel 999/.test(s.message), 'unknown channel refused');
  v.ws.send('{not json');
  await v.status((s) => s.level === 2 && /JSON object/.test(s.message), 'malformed JSON refused');
  v.ws.send(JSON.stringify({ op: 'getParameters', parameterNames: [] }));
  await v.status((s) => s.level === 2 && /not supported/.test(s.message), 'unsupported op refused');
  assert.equal(v.closed, false, 'still connected');
  v.close();
});

test('publishing: refused without the operator role, then a target moves the robot; e-stop from anyone', async () => {
  const op = await new Viewer().ready();
  op.subscribe('/capstack/scene');
  op.subscribe('/capstack/robot');
  op.subscribe('/capstack/events');
  const targets = op.advertise('/capstack/targets', 'capstack.Targets');
  const command = op.advertise('/capstack/command');

  // Find a position task and where its link is now.
  const scene = await op.next('/capstack/scene', (m) => m.entities.some((e) => e.id.startsWith('target/')));
  const taskSpec = model.stack.flat().find((t) => t.type === 'position' || t.type === 'pose');
  assert.ok(taskSpec, 'the demo stack has a position task');
  const entity = scene.entities.find((e) => e.id === `target/${taskSpec.name}`);
  const current = entity.lines[0].points[0];
  const goal = [current.x, current.y, current.z + 0.06];

  op.publish(targets, { targets: { [taskSpec.name]: { position: goal } } });
  await op.status((s) => s.level === 2 && /not_operator/.test(s.message), 'a target from a non-operator is refused');

  op.publish(command, { type: 'take_operator', token: 'wrong' });
  await op.status((s) => s.level === 2 && /bad_token/.test(s.message), 'a wrong token is refused');
  op.publish(command, { type: 'take_operator', token: TOKEN });
  await op.status((s) => s.level === 0 && /take_operator ok/.test(s.message), 'operator role taken');
  await op.next('/capstack/robot', (r) => Number(r.operator) === Number(op.info.metadata.session), 'robot channel names the operator');

  // Stream the target (it also renews the lease) and watch the link approach it.
  const distanceToGoal = (m) => {
    const e = m.entities.find((x) => x.id === `target/${taskSpec.name}`);
    const p = e.lines[0].points[0];
    return Math.hypot(p.x - goal[0], p.y - goal[1], p.z - goal[2]);
  };
  const before = distanceToGoal(scene);
  let streaming = true;
  const stream = (async () => {
    while (streaming) {
      op.publish(targets, { targets: { [taskSpec.name]: { position: goal } } });
      await sleep(20);
    }
  })();
  try {
    await op.next('/capstack/scene', (m) => distanceToGoal(m) < Math.min(0.02, before / 2), 'the link to approach the published target');
    const e = (await op.next('/capstack/scene')).entities.find((x) => x.id === `target/${taskSpec.name}`);
    const shown = e.spheres[0].pose.position;
    assert.ok(Math.hypot(shown.x - goal[0], shown.y - goal[1], shown.z - goal[2]) < 1e-5, 'the scene shows the published target');

    // E-stop from a second client without the operator role; releasing needs the operator.
    const other = await new Viewer().ready();
    const estop = other.advertise('/capstack/estop', 'capstack.EStop');
    other.publish(estop, { engaged: true });
    await other.status((s) => s.level === 0 && /estop ok/.test(s.message), 'e-stop accepted from anyone');
    await op.next('/capstack/robot', (r) => r.estop === true && r.held === true, 'robot e-stopped');
    const log = await until(() => op.events.find((e) => e.name === 'capstack.estop'), 'the estop event on /capstack/events');
    assert.equal(log.level, 3, 'an e-stop is logged as a warning');
    assert.equal(JSON.parse(log.message).event, 'estop');
    conforms(JSON.parse(op.channels.get('/capstack/events').schema), log, 'events');
    other.publish(estop, { engaged: false });
    await other.status((s) => s.level === 2 && /release_estop refused \(not_operator\)/.test(s.message), 'release needs the operator');
    const opEstop = op.advertise('/capstack/estop', 'capstack.EStop');
    op.publish(opEstop, { engaged: false });
    await op.next('/capstack/robot', (r) => r.estop === false, 'e-stop released by the operator');
    other.subscribe('/capstack/robot');
    streaming = false;
    await stream;
    op.close();
    await other.next('/capstack/robot', (r) => r.operator === undefined && r.watchdog === true,
      'the role released and the robot held when the operator disconnects');
    other.close();
  } finally {
    streaming = false;
    await stream;
  }
});

test('bad client publishing: unknown topics, wrong encodings, unadvertised channels, malformed payloads', async () => {
  const v = await new Viewer().ready();
  v.client.advertise({ topic: '/not/ours', encoding: 'json', schemaName: 'x' });
  await v.status((s) => s.level === 2 && /not a client channel/.test(s.message), 'unknown topic refused');
  v.client.advertise({ topic: '/capstack/targets', encoding: 'protobuf', schemaName: 'x' });
  await v.status((s) => s.level === 2 && /encoding must be/.test(s.message), 'wrong encoding refused');
  v.client.sendMessage(4242, new TextEncoder().encode('{}'));
  await v.status((s) => s.level === 2 && /not advertised/.test(s.message), 'unadvertised channel refused');
  const ch = v.advertise('/capstack/targets', 'capstack.Targets');
  v.client.sendMessage(ch, new TextEncoder().encode('{"targets": '));
  await v.status((s) => s.level === 2 && /not valid JSON/.test(s.message), 'malformed payload refused');
  v.publish(ch, { targets: { left_wrist: { position: [0, 0, 'NaN'] } } });
  await v.status((s) => s.level === 2 && /invalid_field|out_of_range/.test(s.message), 'a bad target is refused by the native parser');
  const command = v.advertise('/capstack/command');
  v.client.sendMessage(command, new TextEncoder().encode(`${'{"a":'.repeat(200)}1${'}'.repeat(200)}`));
  await v.status((s) => s.level === 2 && /nested deeper than/.test(s.message), 'deep nesting refused');
  v.publish(command, { type: 'no_such_command' });
  await v.status((s) => s.level === 2 && /unknown_type/.test(s.message), 'an unknown native command refused');
  const estop = v.advertise('/capstack/estop', 'capstack.EStop');
  v.publish(estop, { engaged: 'yes' });
  await v.status((s) => s.level === 2 && /'engaged' must be true or false/.test(s.message), 'a malformed e-stop refused');
  v.client.unadvertise(ch);
  const mark = v.statuses.length;
  v.publish(ch, { targets: {} });
  await v.status((s) => s.level === 2 && /not advertised/.test(s.message), 'an unadvertised channel is refused', 15000, mark);
  assert.equal(v.closed, false);
  const health = await getJson('/healthz');
  assert.equal(health.status, 'ok');
  v.close();
});

test('a client that does not read loses old channel messages, not new ones, and is told so', async () => {
  const v = await new Viewer().ready();
  for (const t of v.channels.keys()) v.subscribe(t);
  await v.next('/capstack/scene');
  v.ws.pause();
  await sleep(6000);
  v.ws.resume();
  await v.status((s) => s.level === 1 && /dropped \d+ messages/.test(s.message), 'a drop report', 20000);
  const metrics = await getText('/metrics');
  const dropped = Number(/capstack_foxglove_messages_dropped_total (\d+)/.exec(metrics)[1]);
  assert.ok(dropped > 0, 'drops counted in /metrics');
  assert.match(metrics, /capstack_foxglove_sessions [1-9]/);
  v.close();
});

test('on shutdown the channels are unadvertised and the connection closes', async () => {
  const v = await new Viewer().ready();
  const ids = [...v.channels.values()].map((c) => c.id).sort();
  const code = await server.stop();
  server = null;
  assert.equal(code, 0);
  await until(() => v.closed, 'the close');
  assert.deepEqual([...v.unadvertised].sort(), ids);
  assert.ok(v.statuses.some((s) => /shutting down/.test(s.message)));
});
