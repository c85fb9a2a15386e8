// Browser tests of the dashboard's layout and status (issue 23): at every supported window size no
// element overflows its panel, the plots fit their row (with the d_s line inside the distance
// plot), no two labels overlap and every number carries its unit; the status shown in the top bar,
// the role badge, the pills and the E-STOP agree (after a reload, a lease lapse); the distance
// colours stay apart for deuteranopes; the targets are locked during an e-stop and can be dragged
// by touch; a web root without its npm modules gives a clear error in the server's log and the page.
//   node --test tests/browser/layout.test.mjs
// Artefacts: build/test-artifacts/layout-<width>x<height>.png (one per size) and
// layout-missing-assets.png; with CAPSTACK_DOCS_SCREENSHOTS=docs/images also the JPEGs that
// docs/dashboard.md shows.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { openDashboard, startServer, sleep, until as untilFor, artifacts, root } from './server.mjs';
import { BAND_HEX } from '../../web/src/colors.js';

const SIZES = [[1024, 768], [1280, 720], [1600, 1000], [1920, 1080], [2560, 1440]];
let session, server, page, consoleErrors;
const until = (fn, what, timeout = 10000) => untilFor(fn, what, timeout);
const hook = (name, ...args) => page.evaluate(([n, a]) => window.capstack[n](...a), [name, args]);

before(async () => {
  session = await openDashboard({ browser: { viewport: { width: SIZES[0][0], height: SIZES[0][1] } } });
  ({ server, page, errors: consoleErrors } = session);
});

after(async () => {
  const code = await session.close();
  assert.equal(code, 0, 'server exits cleanly on SIGTERM');
});

/** Runs in the page: everything the layout must satisfy, as a list of problems (empty: fine). */
function layoutProblems() {
  const problems = [];
  const visible = (el) => {
    if (!el.isConnected || el.closest('[hidden]')) return false;
    const cs = getComputedStyle(el);
    if (cs.display === 'none' || cs.visibility === 'hidden') return false;
    const r = el.getBoundingClientRect();
    return r.width > 0 && r.height > 0;
  };
  const name = (el) => `${el.tagName.toLowerCase()}${el.id ? '#' + el.id : ''}${el.className && typeof el.className === 'string' ? '.' + el.className.trim().split(/\s+/).join('.') : ''}` +
    ` "${(el.textContent || '').trim().slice(0, 30)}"`;
  const inside = (r, box, tol = 1) => r.left >= box.left - tol && r.right <= box.right + tol && r.top >= box.top - tol && r.bottom <= box.bottom + tol;
  const overlap = (a, b) => a.left < b.right - 0.5 && b.left < a.right - 0.5 && a.top < b.bottom - 0.5 && b.top < a.bottom - 0.5;
  const vw = innerWidth, vh = innerHeight;
  const page = { left: 0, top: 0, right: vw, bottom: vh };

  // 1. No element overflows its panel: the top bar, the 3-D view, each plot cell, each side panel.
  const panels = [...document.querySelectorAll('.topbar, .view, .plot-cell, .side > .panel')];
  for (const p of panels) {
    if (!visible(p)) continue;
    const box = p.getBoundingClientRect();
    const sidePanel = p.classList.contains('panel'); // the side panels scroll vertically as a whole
    if (!inside(box, sidePanel ? { ...page, top: -Infinity, bottom: Infinity } : page)) problems.push(`panel ${name(p)} leaves the window`);
    for (const el of p.querySelectorAll('*')) {
      if (!visible(el) || el.closest('.tooltip, .status-details')) continue;
      const r = el.getBoundingClientRect();
      const bounded = sidePanel ? { ...box.toJSON(), top: -Infinity, bottom: Infinity } : box;
      if (!inside(r, bounded)) problems.push(`${name(el)} overflows ${name(p)}: ${JSON.stringify(r)} vs ${JSON.stringify(box)}`);
    }
  }
  // Text cut short (clipped or ellipsed) where it must be read whole.
  for (const el of document.querySelectorAll('.explain .headline, .explain .next, .task .tname, .badge, .btn, .legend span, .perf, .level-head, .target-label, .dist-label, .kv dd, .kv dt, summary')) {
    if (!visible(el)) continue;
    if (el.scrollWidth > el.clientWidth + 1 || el.scrollHeight > el.clientHeight + 1) problems.push(`${name(el)} is cut: ${el.scrollWidth}×${el.scrollHeight} in ${el.clientWidth}×${el.clientHeight}`);
  }
  const side = document.querySelector('.side');
  if (side.scrollWidth > side.clientWidth + 1) problems.push(`the side panel scrolls sideways (${side.scrollWidth} > ${side.clientWidth})`);
  const wrap = document.querySelector('.matrix-wrap'), matrix = document.getElementById('matrix');
  if (matrix.getBoundingClientRect().width > wrap.clientWidth + 1) problems.push('the collision matrix is wider than its panel');

  // 2. The plots fit their row; the distance plot's reference lines are inside its plot area.
  const row = document.querySelector('.plots').getBoundingClientRect();
  for (const c of document.querySelectorAll('.plot')) {
    if (c.parentElement.hidden) continue; // the tracking-error plot: only while the backend measures
    const r = c.getBoundingClientRect();
    if (!inside(r, row) || !inside(r, c.parentElement.getBoundingClientRect())) problems.push(`${c.id} does not fit its row: ${JSON.stringify(r)} vs ${JSON.stringify(row)}`);
  }
  const g = window.capstack.plotGeometry('dist');
  const dist = document.getElementById('plot-dist').getBoundingClientRect();
  if (!g) problems.push('the distance plot was not drawn');
  else {
    if (Math.abs(g.H - dist.height) > 1 || Math.abs(g.W - dist.width) > 1) problems.push(`the distance plot drew ${g.W}×${g.H} in a ${dist.width}×${dist.height} canvas`);
    if (g.T + g.ph > g.H) problems.push('the distance plot area is taller than its canvas');
    if (!g.refs.some((x) => /^d_s /.test(x.label))) problems.push('no d_s line in the distance plot');
    for (const x of g.refs) if (!(x.y >= g.T - 0.5 && x.y <= g.T + g.ph + 0.5)) problems.push(`${x.label} line at y ${x.y} outside the plot area ${g.T}..${g.T + g.ph}`);
  }

  // 3. No two labels overlap: in the view (target and distance labels, toolbar, legend, frame
  //    rate), in the top bar, and in the collision matrix (its row and column labels).
  const groups = [
    [...document.querySelectorAll('.view .target-label, .view .dist-label, .view-toolbar, .view-foot .legend, .view-foot .perf')],
    [...document.querySelectorAll('.topbar > *:not(.status-details)')],
    [...document.querySelectorAll('.legend span')],
  ];
  for (const group of groups) {
    const els = group.filter(visible).filter((el) => el.textContent.trim());
    for (let i = 0; i < els.length; i++) {
      for (let j = i + 1; j < els.length; j++) {
        if (overlap(els[i].getBoundingClientRect(), els[j].getBoundingClientRect())) problems.push(`${name(els[i])} overlaps ${name(els[j])}`);
      }
    }
  }
  const labels = window.capstack.matrixLabels();
  const mw = matrix.clientWidth, mh = matrix.clientHeight;
  for (let i = 0; i < labels.length; i++) {
    const a = labels[i];
    if (a.x < -0.5 || a.y < -0.5 || a.x + a.w > mw + 0.5 || a.y + a.h > mh + 0.5) problems.push(`matrix label "${a.text}" is cut by the canvas`);
    for (let j = i + 1; j < labels.length; j++) {
      const b = labels[j];
      if (a.x < b.x + b.w - 0.5 && b.x < a.x + a.w - 0.5 && a.y < b.y + b.h - 0.5 && b.y < a.y + a.h - 0.5) problems.push(`matrix labels "${a.text}" and "${b.text}" overlap`);
    }
  }

  // 4. Every number in the panels carries its unit (or counts something named after it, or is
  //    an identifier: a level, a session, a tick...).
  const UNIT = /^\s?(?:cm|mm|m\/s|m|µs|ms\/frame|ms|s|Hz|rad\/s|rad|\/s|%|fps|px|×|°|\(m, rad\)|\(m\/s, rad\/s\))(?![A-Za-z])/;
  const COUNTED = /^\s?(?:rows?|active|joints?|capsules?|pairs?|priority|iterations?|it\b|received|holds?|tags?|draws|collision|of\b|more|joint-limit|frames?)/;
  const IDENT = /(?:session|Level|level|tick|version|protocol|frame|slot|object|#|×)\s?$/;
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    const el = n.parentElement;
    if (!el || !visible(el) || el.closest('script, style, .tooltip, option, select, .load-error')) continue;
    if (!el.closest('.topbar, .side, .view')) continue;
    const text = n.textContent;
    for (const m of text.matchAll(/[-−]?\d+(?:\.\d+)*(?:e[-+]?\d+)?/g)) {
      const before = text.slice(0, m.index), after = text.slice(m.index + m[0].length);
      if (/[\w.:|/-]$/.test(before) || /^[:\w]/.test(after) || (m[0].match(/\./g) || []).length > 1) continue; // inside a name, a clock time, a version
      if (UNIT.test(after) || COUNTED.test(after) || IDENT.test(before)) continue;
      problems.push(`number without a unit: "${text.trim().slice(0, 60)}" (${name(el)})`);
    }
  }
  return problems;
}

test('the layout holds at every window size: nothing overflows, plots fit, labels apart, units on numbers', async () => {
  const tStart = Date.now();
  await page.check('#opt-dist'); // distance labels on the nearest pairs: they must fit too
  await page.evaluate(() => { for (const d of document.querySelectorAll('.side > details')) d.open = true; });
  // two targets at one place (set by a second client): their labels must not overlap either
  await page.evaluate(() => new Promise((resolve, reject) => {
    const ws = new WebSocket(`ws://${location.host}/ws`);
    const p = [0.45, 0.0, 1.05];
    const cmds = [{ type: 'take_operator' }, { type: 'set_targets', targets: { left_wrist: { position: p }, right_wrist: { position: p } } }, { type: 'release_operator' }];
    let acks = 0;
    ws.onopen = () => cmds.forEach((c, k) => ws.send(JSON.stringify({ id: k + 1, ...c })));
    ws.onmessage = (e) => {
      const m = JSON.parse(e.data);
      if (m.type === 'error') reject(new Error(e.data));
      if (m.type === 'ack' && ++acks === cmds.length) { ws.close(); resolve(); }
    };
  }));
  await until(async () => {
    const [a, b] = await Promise.all(['left_wrist', 'right_wrist'].map((k) => hook('targetPosition', k)));
    return a && b && Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]) < 1e-6;
  }, 'both targets at one place');
  await page.click('#btn-operator');
  await until(() => page.evaluate(() => window.capstack.role() === 'operator'), 'the operator role');
  const all = [];
  const log = (...a) => { if (process.env.CAPSTACK_TEST_VERBOSE) console.log(...a); };
  log(`setup ${Date.now() - tStart} ms`);
  for (const [w, h] of SIZES) {
    const tr = Date.now();
    await page.setViewportSize({ width: w, height: h });
    log(`resize ${Date.now() - tr} ms`);
    // the plots redraw at 10 Hz and the status at 4 Hz: let both follow the new size
    let problems, tries = 0;
    const t0 = Date.now();
    await until(async () => {
      tries++;
      await sleep(200);
      problems = await page.evaluate(layoutProblems);
      return problems.length === 0;
    }, `the layout at ${w}×${h}`, 3000).catch(() => {});
    const t1 = Date.now();
    await page.screenshot({ path: path.join(artifacts, `layout-${w}x${h}.png`) });
    // CAPSTACK_DOCS_SCREENSHOTS=DIR: JPEGs for docs/dashboard.md too (docs/images/)
    const docs = process.env.CAPSTACK_DOCS_SCREENSHOTS;
    if (docs) await page.screenshot({ path: path.join(docs, `dashboard-${w}x${h}.jpg`), type: 'jpeg', quality: 75 });
    log(`${w}×${h}: layout ${t1 - t0} ms (${tries} checks), screenshot ${Date.now() - t1} ms`);
    if (problems.length) all.push(`${w}×${h}:\n  ${problems.join('\n  ')}`);
    const labels = await page.evaluate(() => document.querySelectorAll('.dist-label:not([hidden])').length);
    if (!labels) all.push(`${w}×${h}: no distance label shown`);
    const view = await hook('canvasStats');
    if (!(view.nonBg > 0.01 * view.total)) all.push(`${w}×${h}: the 3-D view is blank (${JSON.stringify(view)})`);
    log(`size done ${Date.now() - tr} ms`);
  }
  const te = Date.now();
  await page.setViewportSize({ width: 1280, height: 720 }); // for the tests that follow
  log(`end resize ${Date.now() - te} ms`);
  // The two targets at one place: one gizmo shows (not two stacked); a click on the other's
  // label shows that one's instead.
  const gizmos = async () => [await hook('gizmoShown', 'left_wrist'), await hook('gizmoShown', 'right_wrist')];
  const g0 = await until(async () => { const g = await gizmos(); return g[0] !== g[1] ? g : null; }, 'one gizmo for the stacked targets');
  const [shownKey, otherKey] = g0[0] ? ['left_wrist', 'right_wrist'] : ['right_wrist', 'left_wrist'];
  await page.locator('.target-label.stacked', { hasText: otherKey }).click();
  await until(async () => { const g = await gizmos(); return g[otherKey === 'left_wrist' ? 0 : 1] && !g[shownKey === 'left_wrist' ? 0 : 1]; }, `the gizmo of ${otherKey} instead`);
  if (otherKey !== 'left_wrist') await page.locator('.target-label.stacked', { hasText: 'left_wrist' }).click(); // the touch test drags it
  await until(async () => (await gizmos())[0], 'the gizmo of left_wrist');
  assert.deepEqual(all, []);
  assert.deepEqual(consoleErrors, []);
});

/** The status as the page shows it: top bar, badge, connection pill, watchdog indicator, E-STOP. */
const shown = () => page.evaluate(() => ({
  st: window.capstack.status(),
  headline: document.getElementById('status-headline').textContent,
  next: document.getElementById('status-next').textContent,
  badge: document.getElementById('role-badge').textContent,
  pill: document.getElementById('conn-pill').textContent,
  watchdog: document.getElementById('conn-watchdog').textContent,
  estopDisabled: document.getElementById('btn-estop').disabled,
  events: [...document.querySelectorAll('#events li')].map((li) => li.textContent),
}));

/** Every place that shows the status tells the same story. */
function assertAgree(s) {
  const msg = JSON.stringify(s, null, 1);
  const open = s.pill === 'open';
  assert.equal(open, !/Not connected|Connecting/.test(s.headline), `pill and top bar: ${msg}`);
  assert.equal(open, !s.estopDisabled, `the E-STOP is armed exactly when connected: ${msg}`);
  if (!open) return;
  const lapsed = /lease lapsed/.test(s.badge);
  if (/^you are the operator/.test(s.badge)) {
    assert.equal(lapsed, /your operator lease lapsed/.test(s.headline), `badge and top bar on the lease: ${msg}`);
    if (!lapsed) assert.match(s.headline, /follows your targets|E-STOP/, msg);
  } else if (/^operator: session (\d+)/.test(s.badge)) {
    const id = /session (\d+)/.exec(s.badge)[1];
    assert.match(s.headline, new RegExp(`session ${id}|E-STOP`), `the top bar names the operator: ${msg}`);
  } else {
    assert.match(s.badge, /no operator/, msg);
    assert.doesNotMatch(s.headline, /your|session/, msg);
  }
  assert.equal(/robot holds/.test(s.watchdog), /holds still/.test(s.headline), `watchdog indicator and top bar: ${msg}`);
}

test('status agrees everywhere: after a lease lapse (own and another operator\'s) and after a reload', async () => {
  assert.equal(await hook('role'), 'operator');
  assertAgree(await shown());
  const s0 = await shown();
  const holds0 = s0.st.holds, lines0 = s0.events.filter((e) => /watchdog/.test(e)).length;
  // Block the page's main thread: no heartbeat leaves, the server's lease (0.2 s) lapses; twice.
  for (let k = 1; k <= 2; k++) {
    await page.evaluate(() => { const t0 = performance.now(); while (performance.now() - t0 < 700); });
    await until(async () => (await shown()).st.holds >= holds0 + k, `watchdog hold ${k} counted`);
  }
  await sleep(300);
  let s = await shown();
  assertAgree(s);
  // coalesced: one line in the events list counts the holds (with those of the resizes, when
  // they came less than a minute before)
  const lines = s.events.filter((e) => /watchdog/.test(e));
  assert.ok(lines.length <= Math.max(1, lines0 + 1) && /watchdog/.test(s.events[0]), `one watchdog line for the burst: ${lines}`);
  const n = Number(/robot held (\d+)× \(lease timeout\) — (?:following the targets again|holding now)/.exec(lines[0])?.[1]);
  assert.ok(n >= 2 && n <= s.st.holds, `the line counts the holds: ${lines[0]} (${s.st.holds} in all)`);
  assert.match(s.watchdog, new RegExp(`^robot (?:follows|holds) · ${s.st.holds} holds`));

  // Another client takes the role and goes silent: its lease lapses.
  await page.click('#btn-operator'); // give back
  await until(() => page.evaluate(() => window.capstack.role() === 'observer'), 'the role given back');
  await page.evaluate(() => new Promise((resolve) => {
    const ws = new WebSocket(`ws://${location.host}/ws`);
    window.silentOperator = ws;
    ws.onopen = () => ws.send(JSON.stringify({ id: 1, type: 'take_operator' }));
    ws.onmessage = (e) => { if (JSON.parse(e.data).type === 'ack') resolve(); };
  }));
  s = await until(async () => { const x = await shown(); return x.st.lease === 'lapsed' && x.st.role === 'other' ? x : null; }, 'the other operator\'s lease lapsed');
  await sleep(300); // the next 4 Hz redraw
  s = await shown();
  assertAgree(s);
  assert.match(s.badge, /^operator: session \d+ · lease lapsed$/);
  assert.match(s.headline, /holds still: the operator’s lease \(session \d+\) lapsed/);
  await page.evaluate(() => window.silentOperator.close());
  await until(async () => (await shown()).st.operator === null, 'the silent operator gone');

  // A reload: a new session, nothing contradicts (this used to say "Not connected" beside "open").
  await page.reload({ waitUntil: 'load' });
  await until(() => page.evaluate(() => window.capstack && window.capstack.ready()), 'the dashboard after the reload', 20000);
  await sleep(300);
  s = await shown();
  assertAgree(s);
  assert.equal(s.pill, 'open');
  assert.equal(s.estopDisabled, false);
  assert.ok(s.events.every((e) => /^\d\d:\d\d:\d\d/.test(e)), `one time format in the events: ${s.events}`);
  assert.deepEqual(consoleErrors, []);
});

/** Deuteranopia (Machado, Oliveira & Fernandes 2009, severity 1) on linear RGB, then CIELAB. */
function deuteranopeLab(hex) {
  const M = [[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413], [-0.01182, 0.04294, 0.968881]];
  const lin = [1, 3, 5].map((i) => { const c = parseInt(hex.slice(i, i + 2), 16) / 255; return c <= 0.04045 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4; });
  const [r, g, b] = M.map((row) => Math.min(1, Math.max(0, row[0] * lin[0] + row[1] * lin[1] + row[2] * lin[2])));
  const X = (0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.95047, Y = 0.2126 * r + 0.7152 * g + 0.0722 * b, Z = (0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.08883;
  const f = (t) => (t > 0.008856 ? Math.cbrt(t) : 7.787 * t + 16 / 116);
  return [116 * f(Y) - 16, 500 * (f(X) - f(Y)), 200 * (f(Y) - f(Z))];
}
const deltaE = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);

test('the distance bands stay apart for a deuteranope (simulated), the page uses them', async () => {
  const bands = BAND_HEX.map(deuteranopeLab);
  const seps = [[0, 1], [1, 2], [0, 2]].map(([i, j]) => deltaE(bands[i], bands[j]));
  // ΔE*ab 30 is far above "just noticeable" (≈ 2.3); the former red/amber/green had 21 between red and green.
  assert.ok(Math.min(...seps) >= 30, `band separations ΔE ${seps.map((x) => x.toFixed(0))}`);
  const old = ['#ef4444', '#33c773'].map(deuteranopeLab);
  assert.ok(deltaE(old[0], old[1]) < 30, 'the check tells the old palette apart (it failed it)');
  // the legend and the matrix draw the same colours
  const css = await page.evaluate(() => ['near', 'acting', 'far'].map((b) => getComputedStyle(document.querySelector(`.sw.${b}`)).backgroundColor));
  const hex = BAND_HEX.map((h) => `rgb(${[1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16)).join(', ')})`);
  assert.deepEqual(css, hex);
});

test('e-stop locks the targets visibly; a touch drag moves a target when released', async () => {
  await page.setViewportSize({ width: 1280, height: 800 });
  await page.click('#btn-operator');
  await until(() => page.evaluate(() => window.capstack.role() === 'operator'), 'the operator role');
  await page.keyboard.press('Escape');
  await until(() => hook('targetsLocked'), 'the targets locked');
  const labels = await page.evaluate(() => [...document.querySelectorAll('.target-label:not([hidden])')].map((l) => l.textContent));
  assert.ok(labels.length && labels.every((l) => /locked \(e-stop\)/.test(l)), `labels say locked: ${labels}`);
  const before = await hook('targetPosition', 'left_wrist');
  const sent0 = await hook('teleopSent');
  const cdp = await page.context().newCDPSession(page);
  await cdp.send('Emulation.setTouchEmulationEnabled', { enabled: true, maxTouchPoints: 2 });
  const touchDrag = async () => {
    const p = await hook('targetScreen', 'left_wrist');
    await cdp.send('Input.dispatchTouchEvent', { type: 'touchStart', touchPoints: [{ x: p.x, y: p.y }] });
    for (let k = 1; k <= 10; k++) {
      await cdp.send('Input.dispatchTouchEvent', { type: 'touchMove', touchPoints: [{ x: p.x + 4 * k, y: p.y - 3 * k }] });
      await sleep(30);
    }
    await cdp.send('Input.dispatchTouchEvent', { type: 'touchEnd', touchPoints: [] });
  };
  await touchDrag();
  assert.deepEqual(await hook('targetPosition', 'left_wrist'), before, 'a locked target does not move');
  assert.equal(await hook('teleopSent'), sent0, 'nothing sent while locked');
  await page.click('#btn-release');
  await until(async () => !(await hook('targetsLocked')), 'the targets unlocked');
  // the gizmo's centre handle: a touch drag (pointer events, no hover first) moves the target
  await touchDrag();
  await until(async () => (await hook('teleopSent')) > sent0, 'set_targets sent by the touch drag');
  const after = await hook('targetPosition', 'left_wrist');
  assert.ok(Math.hypot(...after.map((x, i) => x - before[i])) > 1e-3, `the target moved by touch: ${before} -> ${after}`);
  await cdp.send('Emulation.setTouchEmulationEnabled', { enabled: false });
  await cdp.detach();
  assert.deepEqual(consoleErrors, []);
});

test('a web root without its npm modules: the server names the files and the command, the page shows the error, E-STOP disabled', async () => {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'capstack-web-'));
  for (const f of ['index.html', 'styles.css', 'prepare.sh', 'package.json', 'package-lock.json']) fs.copyFileSync(path.join(root, 'web', f), path.join(dir, f));
  fs.cpSync(path.join(root, 'web/src'), path.join(dir, 'src'), { recursive: true });
  const bare = await startServer({ webRoot: dir });
  const p = await page.context().newPage(); // the same browser: a second one would take seconds to start
  try {
    const log = bare.log();
    assert.match(log, /dashboard cannot run, missing under the web root: node_modules\/three\/build\/three\.module\.js, node_modules\/three\/examples\/jsm\/controls\/OrbitControls\.js/);
    assert.ok(log.includes(`run: bash ${path.join(dir, 'prepare.sh')}`), `the command to run: ${log}`);
    await p.goto(bare.url, { waitUntil: 'load' });
    await untilFor(() => p.isVisible('#load-error'), 'the load error', 10000);
    const text = await p.textContent('#load-error');
    assert.match(text, /did not load/);
    assert.match(text, /node_modules\/three\/build\/three\.module\.js/);
    assert.match(text, /bash web\/prepare\.sh/);
    const estop = await p.evaluate(() => {
      const b = document.getElementById('btn-estop'), cs = getComputedStyle(b);
      return { disabled: b.disabled, background: cs.backgroundImage + ' ' + cs.backgroundColor, cursor: cs.cursor, hint: b.textContent };
    });
    assert.equal(estop.disabled, true);
    assert.equal(estop.cursor, 'not-allowed');
    assert.doesNotMatch(estop.background, /gradient/, 'not the armed red button');
    assert.match(estop.hint, /not armed/);
    await p.screenshot({ path: path.join(artifacts, 'layout-missing-assets.png') });
  } finally {
    await p.close();
    await bare.stop();
    fs.rmSync(dir, { recursive: true, force: true });
  }
});
