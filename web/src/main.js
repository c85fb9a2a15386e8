// capstack dashboard: wires the WebSocket connection, the model, the 3-D view and the panels.
// See docs/dashboard.md for what each panel shows and docs/protocol.md for the messages.

import { Connection } from './connection.js';
import { SceneView, escapeHtml } from './scene.js';
import { StackPanel, fmtErr } from './stack.js';
import { MatrixView } from './matrix.js';
import { Plot } from './plot.js';
import { SERIES, BAND_HEX } from './colors.js';
import { SensorsPanel } from './sensors.js';
import { PerfMeter } from './perf.js';
import { CameraView } from './camera_view.js';
import { SkeletonLag } from './skeleton_lag.js';
import { SkeletonOverlay } from './skeleton_overlay.js';
import { pairLabel, cm, errorUnit, clock } from './names.js';
import { XrTeleop, xrOptions } from './xr.js';

const $ = (id) => document.getElementById(id);
const TRACKED = 4; // joints in the tracking-error plot (the worst ones)
const TELEOP_PERIOD = 40; // ms between set_targets while dragging (25 Hz)
const MAX_IN_FLIGHT = 8; // set_targets/heartbeats awaiting their ack before we skip a tick

class App {
  constructor() {
    const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
    const base = location.pathname.replace(/[^/]*$/, '');
    this.conn = new Connection(`${proto}//${location.host}${base}ws`);
    this.apiBase = base;
    this.model = null;
    this.modelVersion = -1;
    this.stackVersion = -1;
    this.state = null;
    this.stateDirty = false;
    this.role = 'observer';
    this.operatorSession = null;
    this.watchdogHolds = 0; // watchdog lapses since this page loaded
    this.watchdogLi = null; // the events list's one line for them (updated in place)
    this.statusKey = '';
    this.stateConnects = -1; // the connection (conn.connects) the last state frame came on
    this.inFlight = 0;
    this.lastLeaseRenewal = 0;
    this.lastTeleopSend = 0;
    this.finalSendPending = null;
    this.plotPairs = new Set();
    this.pairEdits = new Set(); // pair editor fields edited since the last Apply
    this.autoPicked = false;
    this.errorsSeen = 0;
    this.fps = 0;
    this.perfMeter = new PerfMeter();
    this.teleopSent = 0;
    this.teleopTimes = new Float64Array(64); // send times of the last set_targets (ring)
    this.slowTicks = 0;
    this.rafs = 0; // animation frames (rendered or not)
    this.idleFrames = 0; // animation frames with nothing to render (since the last resolution check)

    this.view = new SceneView($('view'), { ...viewOptions(new URLSearchParams(location.search)), base,
      onNote: (text, cls) => this.logEvent(text, cls) });
    this.backend = null; // hello's model.backend (the robot backend's name)
    this.lastFault = null; // the last robot_fault event
    this.xr = new XrTeleop(this, xrOptions(new URLSearchParams(location.search)));
    this.stackPanel = new StackPanel($('stack'), this);
    this.matrix = new MatrixView($('matrix'));
    this.sensors = new SensorsPanel(this.view);
    this.cameraView = new CameraView();
    this.cameraView.onImage = () => this.sensors.cameraImage();
    this.skeleton = new SkeletonOverlay(this.view, $('skeleton-status'));
    this.skeletonLag = new SkeletonLag(this.skeleton.statusEl);
    this.plots = {
      dist: new Plot($('plot-dist'), { title: 'Pair distance [cm]', unit: ' cm', scale: 100, digits: 1, min: 0, empty: 'select pairs in the collision matrix', missing: 'culled' }),
      err: new Plot($('plot-err'), { title: 'Task error [m or rad]', log: true, unit: '' }),
      time: new Plot($('plot-time'), { title: 'Tick timing [µs]', unit: ' µs', scale: 1e6, digits: 0, log: true }),
      track: new Plot($('plot-track'), { title: 'Tracking error [mrad or mm]', unit: '', scale: 1e3, digits: 2, log: true, empty: 'no measurement' }),
    };
    this.bindUi();
    this.bindConnection();
    this.installTestHook();
    this.conn.start();
    this.loadModel();
    const pm = this.perfMeter;
    this.conn.onBusy = (ms) => pm.busy(ms); // WebSocket messages (parse + handlers)
    const plots = Object.values(this.plots);
    requestAnimationFrame((t) => this.frame(t));
    setInterval(pm.wrap(() => this.slowTick()), 250);
    setInterval(pm.wrap(() => this.teleopTick()), TELEOP_PERIOD / 2);
    // 10 Hz: without a GPU each redraw of the 2-D canvases costs the renderer and the compositor
    // about as much as its JS (docs/dashboard.md, Performance).
    setInterval(pm.wrap(() => { for (const p of plots) p.draw(); this.matrix.draw(); }), 100);
  }

  // ------------------------------------------------------------------ model
  async loadModel() {
    try {
      const r = await fetch(`${this.apiBase}api/model`, { cache: 'no-store' });
      if (!r.ok) throw new Error(`HTTP ${r.status}`);
      const m = await r.json();
      this.setModel(m);
    } catch (e) {
      this.modelError = String(e.message || e);
      setTimeout(() => this.loadModel(), 1500);
    }
  }

  setModel(m) {
    const first = !this.model;
    this.model = m;
    this.modelVersion = m.version;
    this.modelError = null;
    $('scenario-name').textContent = `${m.scenario} · ${m.robot} · ${m.joints.length} joints · ${m.capsules.length} capsules · ${m.pairs.length} pairs`;
    this.view.setModel(m);
    this.matrix.setModel(m);
    this.stackPanel.setStack(m.stack);
    $('stack-version').textContent = `version ${m.version}`;
    if (first) {
      const sel = $('push-link');
      sel.innerHTML = m.links.map((l) => `<option>${escapeHtml(l.name)}</option>`).join('');
      const tool = m.links.find((l) => /right.*tool/.test(l.name));
      if (tool) sel.value = tool.name;
    }
    this.pairByIndex = new Map(m.pairs.map((p) => [p.index, p]));
    this.jointIndex = new Map(m.joints.map((j) => [j.name, j.index]));
    this.prismatic = new Set(m.links.filter((l) => l.kinematics?.type === 'prismatic').map((l) => l.joint));
    const limit = m.backend?.tracking_limit;
    this.plots.track.setRefs(Number.isFinite(limit) ? [{ value: limit, color: BAND_HEX[0], label: `fault bound ${(limit * 1e3).toFixed(0)} mrad` }] : []);
    $('opt-meshes-box').hidden = !this.view.robot.hasGeometry();
    this.taskUnits = new Map(m.stack.flat().map((t) => [t.name, errorUnit(t.type) ? ` ${errorUnit(t.type)}` : '']));
    // Forget the plotted series of tasks that left the stack.
    const tasks = new Set(m.stack.flat().map((t) => t.name));
    for (const name of [...this.plots.err.series.keys()]) if (!tasks.has(name)) this.plots.err.remove(name);
    this.refreshPairEditor();
    this.updateDistanceRefs();
    if (this.state) this.view.applyState(this.state);
  }

  scheduleModelReload() {
    clearTimeout(this.modelTimer);
    this.modelTimer = setTimeout(() => this.loadModel(), 60);
  }

  // ------------------------------------------------------------------ connection
  bindConnection() {
    const c = this.conn;
    c.addEventListener('hello', (e) => {
      const h = e.detail;
      this.role = h.role;
      this.leaseTimeout = h.lease_timeout || 0.2;
      this.tokenRequired = h.token_required;
      $('conn-server').textContent = `${h.server} (protocol ${h.protocol})`;
      this.backend = h.model?.backend ?? null;
      this.logEvent(`connected as session ${h.session} (${h.role})`);
      this.scheduleModelReload();
      this.updateRole();
    });
    c.addEventListener('statechange', (e) => {
      const s = e.detail;
      const pill = $('conn-pill');
      pill.className = `pill ${s}`;
      pill.textContent = s === 'waiting' ? 'reconnecting' : s;
      $('btn-reconnect').hidden = s !== 'waiting';
      if (s !== 'open') {
        this.role = 'observer';
        this.updateRole();
      }
      this.renderStatus();
    });
    c.addEventListener('disconnected', (e) => {
      this.logEvent(`disconnected (code ${e.detail.code}${e.detail.reason ? ', ' + e.detail.reason : ''})`, 'bad');
    });
    c.addEventListener('state', (e) => this.onState(e.detail));
    c.addEventListener('event', (e) => this.onEvent(e.detail));
    c.addEventListener('message', (e) => this.sensors.onMessage(e.detail));
  }

  onState(s) {
    if (this.state && s.time + 1 < this.state.time) {
      for (const p of Object.values(this.plots)) for (const ser of p.series.values()) ser.clear();
    }
    this.state = s;
    this.stateConnects = this.conn.connects;
    this.stateDirty = true;
    if (s.stack_version !== this.stackVersion) {
      if (this.stackVersion !== -1) this.scheduleModelReload();
      this.stackVersion = s.stack_version;
    }
    if (this.operatorSession !== s.operator) {
      this.operatorSession = s.operator;
      this.updateRole();
    }
    if (!this.model) return;
    if (!this.autoPicked && s.pairs && s.pairs.length) {
      // Start by following the three closest pairs (like the thesis's distance plots).
      this.autoPicked = true;
      [...s.pairs].sort((a, b) => a.d - b.d).slice(0, 3).forEach((p) => this.togglePlot(p.i, true));
    }
    // Plots: one sample per frame into ring buffers.
    const t = s.time;
    if (this.plotPairs.size) {
      let j = 0;
      for (const i of this.plotPairs) {
        const p = s.pairs.find((x) => x.i === i);
        const mp = this.pairByIndex.get(i);
        if (mp) this.plots.dist.push(mp.name, SERIES[j % SERIES.length], t, p ? p.d : NaN, mp.b == null ? pairLabel(mp, s.objects) : mp.name);
        j++;
      }
    }
    let j = 0;
    for (const lv of s.levels || []) {
      for (const task of lv.tasks) {
        if (task.error > 0 || this.plots.err.series.has(task.name)) {
          this.plots.err.push(task.name, SERIES[(j + 4) % SERIES.length], t, task.error, task.name, this.taskUnit(task.name));
        }
        j++;
      }
    }
    this.plotTracking(s, t);
    const measured = !!s.robot?.measured;
    if ($('opt-ghost-box').hidden === measured) $('opt-ghost-box').hidden = !measured;
    if (s.timing) {
      this.plots.time.push('tick', '#5eb1ff', t, s.timing.total);
      this.plots.time.push('solve', '#ff8a5e', t, s.timing.solve);
      this.plots.time.push('distances', '#7fdbca', t, s.timing.distances);
    }
    if (this.view.locked !== !!s.estop) this.view.setLocked(!!s.estop);
    this.matrix.update(s);
    this.sensors.onState(s);
    this.cameraView.onState(s);
    this.skeleton.onState(s);
    this.skeletonLag.onState(s);
  }

  /** Tracking error per joint (|q_measured − the previous tick's command|) while the backend
   *  measures: the TRACKED joints with the largest error over the last 2 s (chosen again once a
   *  second, so that series do not flicker), with the fault bound. */
  plotTracking(s, t) {
    const r = s.robot, cell = $('plot-track-cell');
    const on = !!(r && r.measured && Array.isArray(r.tracking));
    if (cell.hidden === on) {
      cell.hidden = !on;
      cell.parentNode.classList.toggle('four', on);
      this.view.resize();
    }
    if (!on || !this.model) return;
    const plot = this.plots.track, joints = this.model.joints, e = r.tracking;
    if (!this.trackPeak || this.trackPeak.length !== e.length) { this.trackPeak = new Float64Array(e.length); this.trackPicked = -Infinity; }
    const peak = this.trackPeak;
    for (let i = 0; i < e.length; i++) peak[i] = Math.max(peak[i], Math.abs(e[i] ?? 0));
    if (t - this.trackPicked >= 1 || t < this.trackPicked) {
      const worst = [...peak.keys()].sort((a, b) => peak[b] - peak[a]).slice(0, TRACKED).map((i) => joints[i]?.name).filter(Boolean);
      for (const name of [...plot.series.keys()]) if (!worst.includes(name)) plot.remove(name);
      worst.forEach((name) => plot.ensure(name, SERIES[(this.jointIndex.get(name) ?? 0) % SERIES.length]));
      this.trackPicked = t;
      if (t - (this.trackDecay ?? -Infinity) >= 2) { peak.fill(0); this.trackDecay = t; }
    }
    for (const [name, ser] of plot.series) {
      const j = this.jointIndex.get(name);
      plot.push(name, ser.color, t, Math.abs(e[j] ?? NaN), name, this.prismatic?.has(name) ? ' mm' : ' mrad');
    }
  }

  onEvent(ev) {
    const who = ev.session !== undefined && ev.session !== null ? ` by session ${ev.session}${ev.session === this.conn.session ? ' (you)' : ''}` : '';
    let text = ev.event, cls = '';
    switch (ev.event) {
      case 'task_pushed': case 'task_inserted': case 'task_moved':
        text = `${ev.event.replace('task_', 'task ')} ${ev.task} → level ${ev.level}${who}`; this.scheduleModelReload(); break;
      case 'task_popped': case 'task_removed': case 'task_updated':
        text = `${ev.event.replace('task_', 'task ')} ${ev.task}${who}`; this.scheduleModelReload(); break;
      case 'pair_updated':
        text = `pair ${ev.pair}: ${ev.enabled ? 'enabled' : 'disabled'}, d_s ${cm(ev.d_s)}, d_i ${cm(ev.d_i)}, ε ${ev.epsilon} m/s${who}`; this.scheduleModelReload(); break;
      case 'object_appeared': case 'object_removed': text = `${ev.event.replace('_', ' ')}: ${ev.object}`; break;
      case 'object_stale': text = `object ${ev.object} is stale (no update within its ttl)`; cls = 'warn'; break;
      case 'estop': text = `E-STOP engaged${who}`; cls = 'bad'; break;
      case 'estop_released': text = `e-stop released${who}`; break;
      case 'watchdog': this.onWatchdog(ev); return;
      case 'operator':
        this.operatorSession = ev.session;
        text = ev.state === 'taken' ? `operator role taken by session ${ev.session}${ev.session === this.conn.session ? ' (you)' : ''}` : 'operator role released';
        this.updateRole(); break;
      case 'reset': text = `robot reset to home${who}`; break;
      case 'joint_positions_set': text = `joint positions set${who}`; break;
      case 'shutdown': text = 'server shutting down'; cls = 'bad'; break;
      case 'robot_fault':
        this.lastFault = ev;
        text = `robot fault: ${faultText(ev)} — the robot holds; Release acknowledges it once the measurement is good`; cls = 'bad'; break;
      case 'robot_fault_cleared': text = `robot fault (${ev.cause.replace(/_/g, ' ')}) acknowledged${who}`; break;
    }
    this.logEvent(text, cls, ev.time);
  }

  /** Watchdog lapses come in bursts under load (hold, recover, hold... every few tenths of a
   *  second): one line in the events list counts them and says the latest state. */
  onWatchdog(ev) {
    const lapsed = ev.state === 'lapsed';
    if (lapsed) this.watchdogHolds++;
    const now = performance.now();
    let li = this.watchdogLi;
    if (!li || !li.isConnected || now - this.watchdogLiAt > 60000) {
      li = this.watchdogLi = this.logEvent('', '', ev.time);
      this.watchdogFirst = this.watchdogHolds - (lapsed ? 1 : 0);
    } else if (li !== li.parentNode.firstChild) li.parentNode.prepend(li);
    this.watchdogLiAt = now;
    if (lapsed) this.watchdogLastReason = ev.reason;
    const n = this.watchdogHolds - this.watchdogFirst;
    const why = (this.watchdogLastReason || 'no lease').replace(/_/g, ' ');
    li.className = `watchdog${lapsed ? ' warn' : ''}`;
    li.dataset.holds = String(n);
    if (ev.time !== undefined) li.title = `controller time ${ev.time.toFixed(2)} s`;
    li.innerHTML = `<span class="t">${clock()}</span>watchdog: ` + (n ? `robot held ${n}× (${escapeHtml(why)}) — ` : '') +
      (lapsed ? 'holding now' : 'following the targets again');
    this.renderStatus();
  }

  /** Sends a command; errors are shown as a toast. Resolves with the ack or null. */
  async command(type, fields = {}, { quiet = false } = {}) {
    try {
      const ack = await this.conn.send(type, fields);
      if (ack.stack) this.scheduleModelReload();
      return ack;
    } catch (e) {
      if (!quiet) this.toast(`${type}: ${e.code === 'not_operator' ? 'take the operator role first' : e.message}`);
      return null;
    }
  }

  // ------------------------------------------------------------------ operator + teleoperation
  isOperator() {
    return this.conn.state === 'open' && this.conn.session != null && this.operatorSession === this.conn.session;
  }

  updateRole() {
    const me = this.isOperator();
    this.role = me ? 'operator' : 'observer';
    const b = $('btn-operator');
    b.textContent = me ? 'Give back' : 'Take operator';
    b.classList.toggle('holding', me);
    b.title = me ? 'Release the operator role (the robot holds until someone takes it)' : 'Take the operator role (needed to move targets, edit the stack and pairs)';
    this.view.setGizmoEnabled($('opt-gizmos').checked);
    $('btn-release').disabled = !me || !(this.state && this.state.estop);
    this.renderStatus();
  }

  async toggleOperator() {
    if (this.isOperator()) {
      await this.command('release_operator');
      return;
    }
    const fields = {};
    if (this.tokenRequired) {
      let token = sessionStorage.getItem('capstack.token');
      if (!token) token = prompt('Operator token');
      if (!token) return;
      fields.token = token;
    }
    const ack = await this.command('take_operator', fields);
    if (ack) {
      if (fields.token) sessionStorage.setItem('capstack.token', fields.token);
      this.operatorSession = ack.session ?? this.conn.session;
      this.lastLeaseRenewal = performance.now();
      this.updateRole();
    } else if (fields.token) sessionStorage.removeItem('capstack.token');
  }

  /** Runs every TELEOP_PERIOD/2: streams the dragged target, otherwise keeps the lease alive. */
  teleopTick() {
    if (!this.isOperator()) return;
    const now = performance.now();
    const h = this.view.activeDrag || this.finalSendPending;
    if (h && now - this.lastTeleopSend >= TELEOP_PERIOD - 2) {
      if (this.inFlight >= MAX_IN_FLIGHT) return;
      const final = !this.view.activeDrag;
      this.sendTarget(h, now, final);
      if (final) this.finalSendPending = null;
      return;
    }
    // In the headset the XR frame loop owns the lease: renewed only while a hand is engaged.
    if (!this.xr.presenting) this.renewLease(now);
  }

  renewLease(now) {
    const leaseMs = (this.leaseTimeout || 0.2) * 1000;
    if (now - this.lastLeaseRenewal >= Math.min(50, leaseMs / 4) && this.inFlight < MAX_IN_FLIGHT) {
      this.lastLeaseRenewal = now;
      this.inFlight++;
      this.conn.send('heartbeat').catch(() => {}).finally(() => this.inFlight--);
    }
  }

  /** A target from the headset (web/src/xr.js); skipped while too many sends await their ack. */
  sendXrTarget(task, spec, now) {
    if (this.inFlight >= MAX_IN_FLIGHT) return;
    this.lastTeleopSend = now;
    this.lastLeaseRenewal = now;
    this.inFlight++;
    this.teleopSent++;
    this.teleopTimes[this.teleopSent % this.teleopTimes.length] = now;
    this.conn.send('set_targets', { targets: { [task]: spec } })
      .catch((e) => { if (e.code !== 'disconnected') this.toast(`set_targets: ${e.message}`); })
      .finally(() => this.inFlight--);
  }

  /** A hand's gripper command from the headset (web/src/xr.js): 0 open … 1 closed. */
  sendGripper(task, value) {
    this.conn.send('gripper', { task, value })
      .catch((e) => { if (e.code !== 'disconnected') this.toast(`gripper: ${e.message}`); });
  }

  sendTarget(h, now, final) {
    const p = h.anchor.position;
    const pos = [round(p.x), round(p.y), round(p.z)];
    // Feed-forward velocity: the handle's filtered finite-difference velocity (zero on release).
    const dt = (now - (h.lastSentAt || now)) / 1000;
    const v = h.vel || (h.vel = [0, 0, 0]);
    if (h.lastSent && dt > 0 && !final) {
      for (let k = 0; k < 3; k++) v[k] = 0.6 * v[k] + 0.4 * ((pos[k] - h.lastSent[k]) / dt);
    } else if (final) v.fill(0);
    h.lastSent = pos;
    h.lastSentAt = now;
    let spec;
    switch (h.kind) {
      case 'gaze': spec = { point: pos }; break;
      case 'point': spec = { points: { [h.point]: pos } }; break;
      case 'orientation': spec = { orientation: quat(h.anchor.quaternion) }; break;
      case 'pose': spec = { position: pos, orientation: quat(h.anchor.quaternion), velocity: v.map(round) }; break;
      default: spec = { position: pos, velocity: v.map(round) };
    }
    this.lastTeleopSend = now;
    this.lastLeaseRenewal = now;
    this.inFlight++;
    this.teleopSent++;
    this.teleopTimes[this.teleopSent % this.teleopTimes.length] = now;
    this.conn.send('set_targets', { targets: { [h.task]: spec } })
      .catch((e) => { if (e.code !== 'disconnected') this.toast(`set_targets: ${e.message}`); })
      .finally(() => this.inFlight--);
  }

  // ------------------------------------------------------------------ e-stop
  estop() {
    this.conn.send('estop').then(() => this.toast('E-stop engaged: every joint velocity is zero', 'ok'))
      .catch((e) => this.toast(`E-STOP NOT SENT: ${e.message}`));
  }

  // ------------------------------------------------------------------ UI
  bindUi() {
    $('btn-estop').addEventListener('click', () => this.estop());
    $('btn-release').addEventListener('click', () => this.command('release_estop'));
    $('btn-operator').addEventListener('click', () => this.toggleOperator());
    $('btn-reconnect').addEventListener('click', () => this.conn.reconnectNow());
    $('btn-reset').addEventListener('click', () => this.command('reset'));
    $('sel-rate').addEventListener('change', (e) => this.command('subscribe', { state: true, events: true, rate: Number(e.target.value) }));
    window.addEventListener('keydown', (e) => {
      const typing = e.target.closest && e.target.closest('input, select, textarea');
      if (e.key === 'Escape' || (e.code === 'Space' && !typing)) {
        e.preventDefault();
        this.estop();
      } else if (!typing && (e.key === 'r' || e.key === 't')) {
        this.view.setGizmoMode(e.key === 'r' ? 'rotate' : 'translate');
      }
    });
    // View toggles, kept in localStorage across reloads (capstack.view.<name>).
    const toggle = (id, apply, initial = true) => {
      const el = $(id), key = `capstack.view.${id.slice(4)}`;
      try { const saved = localStorage.getItem(key); if (saved !== null) el.checked = saved === '1'; } catch { /* storage disabled */ }
      el.addEventListener('change', () => {
        try { localStorage.setItem(key, el.checked ? '1' : '0'); } catch { /* storage disabled */ }
        apply(el.checked);
      });
      if (initial) apply(el.checked);
    };
    toggle('opt-frames', (on) => this.view.setShowFrames(on));
    toggle('opt-far', (on) => { this.view.showFarPairs = on; if (this.state) this.view.applyState(this.state); });
    toggle('opt-gizmos', (on) => this.view.setGizmoEnabled(on), false); // updateRole applies it
    toggle('opt-dist', (on) => this.view.setDistanceLabels(on));
    toggle('opt-capsules', (on) => this.view.setShowCapsules(on));
    toggle('opt-meshes', (on) => this.view.setShowMeshes(on));
    toggle('opt-ghost', (on) => this.view.setShowGhost(on));
    $('btn-details').addEventListener('click', () => {
      const d = $('status-details');
      d.hidden = !d.hidden;
      $('btn-details').setAttribute('aria-expanded', String(!d.hidden));
      this.renderStatus(true);
    });
    $('btn-view-reset').addEventListener('click', () => {
      this.view.resetCamera();
    });
    this.view.addEventListener('dragstart', (e) => {
      if (this.view.locked) this.toast('Targets are locked while the e-stop is engaged');
      else if (!this.isOperator()) this.toast('Take the operator role to move targets');
      this.lastTeleopSend = 0;
      e.detail.lastSent = null;
    });
    this.view.addEventListener('dragend', (e) => { if (this.isOperator()) this.finalSendPending = e.detail; });

    // stack
    $('btn-pop').addEventListener('click', () => this.command('pop_task'));
    $('btn-push-toggle').addEventListener('click', () => { $('push-form').hidden = !$('push-form').hidden; });
    $('push-form').addEventListener('submit', (e) => {
      e.preventDefault();
      const f = new FormData(e.target);
      const task = { name: f.get('name'), type: f.get('type') };
      if (task.type !== 'posture') task.link = f.get('link');
      if (task.type === 'posture') task.reference = 'home';
      const gain = Number(f.get('gain'));
      if (Number.isFinite(gain)) task.gain = gain;
      const level = f.get('level');
      if (level === '' || level === null) this.command('push_task', { task });
      else this.command('insert_task', { level: Number(level), share: f.get('share') === 'on', task });
    });

    // collision matrix
    this.matrix.addEventListener('select', (e) => {
      if (e.detail !== this.selectedPair) this.pairEdits.clear();
      this.selectedPair = e.detail; this.matrix.selected = e.detail; this.matrix.dirty = true; this.refreshPairEditor();
    });
    // Fields the user has typed into keep their text until Apply (or another pair is selected):
    // a model reload in between (any pair_updated event, e.g. from the enabled box) must not put
    // the old values back under the user's hands.
    for (const id of ['pe-eps', 'pe-ds', 'pe-di']) $(id).addEventListener('input', () => this.pairEdits.add(id));
    this.matrix.addEventListener('toggle', (e) => {
      const p = this.pairByIndex.get(e.detail);
      if (p) this.command(p.enabled ? 'disable_pair' : 'enable_pair', pairRef(p, this.state));
    });
    $('pe-enabled').addEventListener('change', (e) => {
      const p = this.pairByIndex.get(this.selectedPair);
      if (!p) return;
      // Until the server answers, a model reload (from an earlier event) must not flip the box back.
      this.pairEdits.add('pe-enabled');
      this.command(e.target.checked ? 'enable_pair' : 'disable_pair', pairRef(p, this.state)).then((a) => {
        this.pairEdits.delete('pe-enabled');
        if (!a) e.target.checked = p.enabled;
      });
    });
    $('pe-plot').addEventListener('change', (e) => this.togglePlot(this.selectedPair, e.target.checked));
    $('pe-apply').addEventListener('click', () => {
      const p = this.pairByIndex.get(this.selectedPair);
      if (!p) return;
      const params = {};
      for (const [id, k] of [['pe-eps', 'epsilon'], ['pe-ds', 'd_s'], ['pe-di', 'd_i']]) {
        const v = Number($(id).value);
        if ($(id).value !== '' && Number.isFinite(v)) params[k] = v;
      }
      this.command('update_pair', { ...pairRef(p, this.state), params }).then((a) => { if (a) this.pairEdits.clear(); });
    });
  }

  refreshPairEditor() {
    const p = this.pairByIndex?.get(this.selectedPair);
    $('pair-editor').hidden = !p;
    if (!p) return;
    $('pe-name').textContent = pairLabel(p, this.state?.objects);
    if (!this.pairEdits.has('pe-enabled')) $('pe-enabled').checked = p.enabled;
    $('pe-plot').checked = this.plotPairs.has(p.index);
    for (const [id, k] of [['pe-eps', 'epsilon'], ['pe-ds', 'd_s'], ['pe-di', 'd_i']]) {
      if (document.activeElement !== $(id) && !this.pairEdits.has(id)) $(id).value = p[k];
    }
  }

  togglePlot(i, on) {
    const p = this.pairByIndex?.get(i);
    if (!p) return;
    if (on) this.plotPairs.add(i); else { this.plotPairs.delete(i); this.plots.dist.remove(p.name); }
    this.matrix.plotted = this.plotPairs;
    this.matrix.dirty = true;
    this.updateDistanceRefs();
  }

  updateDistanceRefs() {
    const refs = [];
    const ds = new Set(), di = new Set();
    for (const i of this.plotPairs) {
      const p = this.pairByIndex?.get(i);
      if (p) { ds.add(p.d_s); di.add(p.d_i); }
    }
    for (const v of ds) refs.push({ value: v, color: BAND_HEX[0], label: `d_s ${cm(v)}` });
    for (const v of di) refs.push({ value: v, color: `${BAND_HEX[1]}cc`, label: `d_i ${cm(v)}`, dash: [2, 4] });
    this.plots.dist.setRefs(refs);
  }

  /** One line in the events list, stamped with the wall-clock time it arrived (one format for
   *  the page's and the server's events; the server's control time is in its tooltip). */
  logEvent(text, cls = '', time) {
    const ul = $('events');
    const li = document.createElement('li');
    if (cls) li.className = cls;
    if (time !== undefined) li.title = `controller time ${time.toFixed(2)} s`;
    li.innerHTML = `<span class="t">${clock()}</span>${escapeHtml(text)}`;
    ul.prepend(li);
    while (ul.children.length > 80) ul.lastChild.remove();
    return li;
  }

  toast(text, kind = '') {
    const el = $('toast');
    el.textContent = text;
    el.className = `toast ${kind}`;
    el.hidden = false;
    clearTimeout(this.toastTimer);
    this.toastTimer = setTimeout(() => { el.hidden = true; }, 3500);
  }

  // ------------------------------------------------------------------ loops
  frame(t) {
    requestAnimationFrame(this.frameCallback || (this.frameCallback = (tt) => this.frame(tt)));
    this.rafs++;
    if (this.xr.presenting) return; // the immersive session's frame loop renders (web/src/xr.js)
    const t0 = performance.now();
    let applied = 0;
    if (this.stateDirty && this.model) {
      this.stateDirty = false;
      this.view.applyState(this.state);
      applied = performance.now() - t0;
    }
    // Only when something changed (a state frame, the camera, a gizmo, the pointer...).
    if (!this.view.wantsRender()) { this.idleFrames++; return; }
    this.view.render();
    this.perfMeter.frame(t, performance.now() - t0, applied);
  }

  slowTick() {
    const c = this.conn;
    const now = performance.now();
    const frames = this.perfMeter.frames;
    if (this.fpsT) this.fps = ((frames - this.fpsFrames) * 1000) / (now - this.fpsT);
    this.fpsT = now;
    this.fpsFrames = frames;
    const workMs = this.perfMeter.recentWork();
    // Lower the resolution only when the page wanted to render (nearly) every frame and could not
    // keep up; state frames arriving in bursts leave a few animation frames idle even then.
    if (++this.slowTicks % 4 === 0) {
      const rafs = this.rafs - (this.rafsAtCheck || 0);
      const fps = this.checkT ? ((frames - this.checkFrames) * 1000) / (now - this.checkT) : this.fps;
      this.view.adaptResolution(fps, this.idleFrames <= 0.25 * rafs);
      this.idleFrames = 0;
      this.rafsAtCheck = this.rafs;
      this.checkT = now;
      this.checkFrames = frames;
    }
    $('perf').textContent = `${this.fps.toFixed(0)} fps · JS ${workMs.toFixed(1)} ms/frame · ${this.view.renderer.info.render.calls} draws` +
      (this.view.pixelRatio < this.view.maxPixelRatio ? ` · resolution ×${this.view.pixelRatio.toFixed(1)}` : '');
    $('conn-session').textContent = c.session != null ? `#${c.session} · ${this.role}` : '—';
    $('conn-rtt').textContent = Number.isFinite(c.rtt) ? `${(c.rtt * 1000).toFixed(1)} ms (last ${(c.rttLast * 1000).toFixed(1)} ms)` : '—';
    const age = c.frameAge();
    $('conn-age').textContent = Number.isFinite(age) ? `${(age * 1000).toFixed(0)} ms ago` : 'none yet';
    $('conn-age').className = age > 0.5 ? 'warn' : '';
    $('conn-frames').textContent = `${c.framesReceived} received · ${c.receiveRate().toFixed(0)} Hz`;
    $('conn-dropped').textContent = `${c.framesDropped} frame${c.framesDropped === 1 ? '' : 's'}`;
    if (c.state === 'waiting') $('conn-pill').textContent = `reconnecting in ${Math.max(0, (c.reconnectAt - now) / 1000).toFixed(1)} s`;
    const s = this.state;
    if (s) $('conn-control').textContent = `tick ${s.tick} · t ${s.time.toFixed(1)} s · ${s.status} (${s.iterations} it) · jitter ${(s.timing.jitter * 1e6).toFixed(0)} µs`;
    // Idle round-trip probe: an observer sends nothing else, so re-send its subscription every 2 s.
    if (c.state === 'open' && !this.isOperator() && now - (this.lastProbe || 0) > 2000) {
      this.lastProbe = now;
      c.send('subscribe', { ...c.subscription }).catch(() => {});
    }
    if (s) this.stackPanel.update(s);
    $('btn-release').disabled = !this.isOperator() || !(s && s.estop);
    this.refreshPairEditorDistance();
    this.renderStatus();
  }

  refreshPairEditorDistance() {
    if (this.selectedPair === undefined || !this.state) return;
    const sp = this.state.pairs.find((p) => p.i === this.selectedPair);
    $('pe-d').textContent = sp ? `d = ${cm(sp.d)}${sp.active ? ' · active' : ''}`
      : 'd not computed: culled (the bounding spheres are far apart)';
  }

  /** The unit of a task's error, with a leading space (' m', ' rad'; '' when it has none). */
  taskUnit(name) {
    return this.taskUnits?.get(name) ?? '';
  }

  /** One reading of the connection, the role, the lease and the robot: the top bar, the role
   *  badge, the watchdog indicator, the E-STOP button and the view's banner are all drawn from it,
   *  so they cannot contradict each other. */
  status() {
    const c = this.conn, s = this.state, m = this.model;
    const open = c.state === 'open';
    const live = open && !!s && !!m && this.stateConnects === c.connects; // a frame of this connection
    const me = this.isOperator();
    const op = live ? s.operator : null;
    const role = !open ? 'offline' : me ? 'operator' : op != null ? 'other' : 'observer';
    let robot = 'unknown';
    const fault = live ? s.robot?.fault ?? null : null;
    if (live) robot = s.estop ? 'estop' : fault ? 'fault' : s.watchdog ? 'holding' : 'following';
    const lease = !live || op == null ? 'none' : s.watchdog ? 'lapsed' : 'live';
    let headline, next = '', level = '';
    if (!open) {
      level = 'bad';
      headline = c.state === 'waiting'
        ? `Not connected to the controller — retrying in ${Math.max(0, (c.reconnectAt - performance.now()) / 1000).toFixed(1)} s.`
        : 'Connecting to the controller…';
      next = 'The view shows the last known state; this page cannot stop the robot until it is connected.';
    } else if (!live) {
      headline = this.modelError ? `Connected, but the robot model does not load (${this.modelError}); retrying…` : 'Connected — waiting for the robot\u2019s state…';
    } else if (robot === 'estop') {
      level = 'bad';
      headline = 'E-STOP engaged: the robot is stopped (every joint velocity is zero).';
      next = me ? 'When it is safe, press Release. The targets are locked until then.'
        : op == null ? 'To release it, take the operator role, then press Release.' : `The operator (session ${op}) can release it.`;
    } else if (robot === 'fault') {
      level = 'bad';
      headline = `Robot fault: the robot holds (${faultText(this.lastFault && this.lastFault.cause === fault ? this.lastFault : { cause: fault })}).`;
      next = me ? 'Check the robot; press Release to acknowledge once its measurement is good again.'
        : op == null ? 'To acknowledge it, take the operator role, then press Release.' : `The operator (session ${op}) can acknowledge it with Release.`;
    } else if (robot === 'holding') {
      level = 'warn';
      if (me) {
        headline = 'The robot holds still: your operator lease lapsed.';
        next = 'It follows your targets again as soon as this page\u2019s heartbeats reach the server.';
      } else if (op != null) {
        headline = `The robot holds still: the operator\u2019s lease (session ${op}) lapsed.`;
        next = 'Wait for the operator, or take the role when they give it back.';
      } else {
        headline = 'The robot holds still: nobody is operating it.';
        next = 'Take the operator role to drag the yellow targets.';
      }
    } else if (me) {
      headline = 'The robot follows your targets.';
      next = 'Drag a yellow target to move it; Esc or Space stops it.';
    } else if (op != null) {
      headline = `The robot follows the targets of the operator (session ${op}).`;
      next = 'You are watching. Esc or Space stops the robot.';
    } else {
      headline = 'The robot follows its targets.';
      next = 'Take the operator role to drag the yellow targets.';
    }
    const backend = this.backend, measured = live && !!s.robot?.measured;
    const health = !live ? 'unknown' : fault ? 'fault' : measured ? 'ok' : 'open loop';
    return { conn: c.state, role, robot, lease, operator: op, headline, next, level, holds: this.watchdogHolds,
      backend, health, fault };
  }

  /** Draws the status everywhere it is shown (at 4 Hz and on every change of role or link). */
  renderStatus(force = false) {
    const st = this.status(), s = this.state;
    this.shownStatus = st;
    const key = `${st.conn}|${st.role}|${st.robot}|${st.lease}|${st.operator}|${st.headline}|${st.holds}|${st.backend}|${st.health}`;
    const detailsOpen = !$('status-details').hidden;
    if (key === this.statusKey && !force && !detailsOpen) return;
    this.statusKey = key;
    const h = $('status-headline');
    h.textContent = st.headline;
    h.className = `headline ${st.level}`;
    $('status-next').textContent = st.next;
    const badge = $('role-badge');
    const lapsed = st.role === 'operator' && st.lease === 'lapsed';
    badge.className = `badge ${st.role === 'operator' ? 'operator' : st.role === 'other' ? 'other' : ''}${lapsed ? ' lapsed' : ''}`;
    badge.textContent = st.role === 'offline' ? 'offline' : st.role === 'operator' ? (lapsed ? 'you are the operator · lease lapsed' : 'you are the operator')
      : st.role === 'other' ? `operator: session ${st.operator}${st.lease === 'lapsed' ? ' · lease lapsed' : ''}` : 'observer · no operator';
    const rb = $('robot-badge');
    // Only for a measuring backend: the kinematic one has no health to report (and the badge would
    // wrap the top bar at 1280 px, moving the view under a touch drag: layout.test.mjs, test 4).
    rb.hidden = !st.backend || st.health === 'open loop';
    if (st.backend) {
      // "MuJoCo 2.2.2 physics, 4 substeps of 0.5 ms per tick" → "MuJoCo physics" (the whole name in the tooltip)
      const short = st.backend.split(',')[0].replace(/\s+v?\d[\d.]*/g, '');
      rb.textContent = `${short} · ${st.health === 'fault' ? `fault: ${st.fault.replace(/_/g, ' ')}` : st.health}`;
      rb.className = `badge ${st.health === 'fault' ? 'robot-fault' : st.health === 'ok' ? 'robot-ok' : ''}`;
      rb.title = `Robot backend: ${st.backend}. ` + (st.health === 'fault' ? `Fault: ${faultText(this.lastFault && this.lastFault.cause === st.fault ? this.lastFault : { cause: st.fault })}; the robot holds until Release acknowledges it.`
        : st.health === 'ok' ? 'Its measurement is good; the loop closes on it.' : st.health === 'open loop' ? 'It measures nothing: the loop runs on its own integration.' : '');
    }
    const wd = $('conn-watchdog');
    wd.textContent = st.robot === 'unknown' ? '—' : `${st.robot === 'holding' ? 'robot holds' : st.robot === 'estop' ? 'e-stop' : st.robot === 'fault' ? 'robot fault' : 'robot follows'} · ${st.holds} hold${st.holds === 1 ? '' : 's'} since this page connected`;
    wd.className = st.robot === 'holding' ? 'warn' : '';
    // The E-STOP is armed only when this page can reach the controller.
    const estop = $('btn-estop');
    const armed = st.conn === 'open';
    estop.disabled = !armed;
    estop.title = armed ? 'Emergency stop: every joint velocity is zero from the next tick (shortcut: Esc or Space)'
      : 'Not armed: the dashboard is not connected to the controller';
    $('estop-hint').textContent = armed ? 'Esc / Space' : 'not armed';
    estop.classList.toggle('engaged', st.robot === 'estop');
    const msg = $('view-msg');
    if (st.conn !== 'open') {
      msg.hidden = false;
      msg.className = 'overlay-msg';
      msg.textContent = st.conn === 'waiting' ? 'Connection lost — reconnecting…' : 'Connecting…';
    } else if (st.robot === 'estop') {
      msg.hidden = false;
      msg.className = 'overlay-msg is-estop';
      msg.textContent = 'E-STOP — every joint velocity is zero; targets locked';
    } else msg.hidden = true;
    if (detailsOpen) $('status-details').innerHTML = this.details(st, s);
  }

  /** The technical sentences behind the status line (shown by "details"). */
  details(st, s) {
    const m = this.model;
    const parts = [`<b>Link:</b> ${escapeHtml(st.conn)}; role: ${escapeHtml(st.role)}; operator lease: ${escapeHtml(st.lease)}; ` +
      `watchdog holds since this page connected: ${st.holds}.`];
    if (!s || !m || st.robot === 'unknown') return parts.join('<br>');
    const active = s.pairs.filter((p) => p.active);
    let closest = null;
    for (const p of s.pairs) if (!closest || p.d < closest.d) closest = p;
    let worst = null;
    for (const lv of s.levels) for (const t of lv.tasks) if (t.error > 0 && (!worst || t.error > worst.error)) worst = t;
    parts.push(`<b>${m.stack.length} priority levels</b> solved at ${m.rate} Hz (${escapeHtml(s.status)}, ${s.iterations} iterations, ${(s.timing.total * 1e6).toFixed(0)} µs per tick).`);
    const cp = closest && this.pairByIndex?.get(closest.i);
    parts.push(`${s.pairs.length} of ${s.pairs.length + s.culled} pairs evaluated (the others culled: bounding spheres far apart); ` +
      (active.length ? `<span class="warn">${active.length} collision constraint${active.length > 1 ? 's' : ''} active</span>` : 'no collision constraint active') +
      (closest ? ` — closest <b>${escapeHtml(cp ? pairLabel(cp, s.objects) : closest.name)}</b> at ${cm(closest.d)}` : '') + '.');
    if (worst) parts.push(`Largest task error: <b>${escapeHtml(worst.name)}</b> ${fmtErr(worst.error)}${this.taskUnit(worst.name)}.`);
    return parts.join('<br>');
  }

  // ------------------------------------------------------------------ read-only test hook
  installTestHook() {
    const app = this;
    window.capstack = Object.freeze({
      ready: () => !!(app.model && app.state && app.view.stateApplied),
      /** The robot's visual meshes (web/src/robot_meshes.js): counts, what is drawn (meshes,
       *  vertices) in the solid and the ghost. */
      robotMeshes: () => app.view.robot.stats(),
      /** The commanded robot's ghost: drawn, its largest link offset from the measured robot [m]. */
      ghost: () => ({ drawn: app.view.ghostDrawn, offset: app.view.ghostOffset, meshes: app.view.robot.ghostShown }),
      /** The page's forward kinematics of the last frame's q against its link poses [m]. */
      fkError: () => app.view.fkError(),
      capsuleCount: () => app.view.capsuleCount(),
      pairLineCount: () => app.view.pairCount,
      canvasStats: () => app.view.canvasStats(),
      modelVersion: () => app.modelVersion,
      connection: () => ({ state: app.conn.state, session: app.conn.session, rtt: app.conn.rtt, framesReceived: app.conn.framesReceived,
        framesDropped: app.conn.framesDropped, age: app.conn.frameAge(), connects: app.conn.connects,
        rate: app.conn.receiveRate(), subscription: { ...app.conn.subscription },
        backoff: [...app.conn.backoff], lastBackoff: [...(app.conn.lastBackoff || [])] }),
      role: () => app.role,
      /** The status the top bar, badge, watchdog indicator and E-STOP were last drawn from. */
      status: () => ({ ...(app.shownStatus || app.status()) }),
      /** Where the last draw of a plot put its plot area and reference lines (CSS px in the canvas). */
      plotGeometry: (name) => (app.plots[name].geom ? JSON.parse(JSON.stringify(app.plots[name].geom)) : null),
      /** The collision matrix's row and column labels as drawn (CSS px in the canvas). */
      matrixLabels: () => app.matrix.labelRects.map((r) => ({ ...r })),
      targetsLocked: () => app.view.locked,
      /** Whether a target's gizmo shows and takes drags (not hidden, locked or stacked under another). */
      gizmoShown: (key) => { const h = app.view.targets.get(key); return !!h && h.helper.visible && h.gizmo.enabled; },
      lastState: () => app.state && JSON.parse(JSON.stringify({ seq: app.state.seq, q: app.state.q, estop: app.state.estop, operator: app.state.operator,
        watchdog: app.state.watchdog, targets: app.state.targets, capsules: app.state.capsules, links: app.state.links,
        pairs: app.state.pairs, objects: app.state.objects })),
      targetNames: () => [...app.view.targets.keys()],
      skeletonLines: () => app.skeleton.lineCount(),
      /** Screen position (CSS px, page coordinates) of a target handle's centre. */
      targetScreen: (key) => { const h = app.view.targets.get(key); return h ? app.view.screenOf(h.anchor) : null; },
      targetPosition: (key) => { const h = app.view.targets.get(key); return h ? h.anchor.position.toArray() : null; },
      teleopSent: () => app.teleopSent,
      /** Send times [ms, performance.now()] of the last (up to 64) set_targets, oldest first. */
      teleopTimes: () => {
        const r = app.teleopTimes, n = Math.min(app.teleopSent, r.length), out = [];
        for (let k = app.teleopSent - n + 1; k <= app.teleopSent; k++) out.push(r[k % r.length]);
        return out;
      },
      /** Link triads drawn (0 while hidden) and each one's origin (from the line batch). */
      linkFrames: () => {
        const v = app.view;
        if (!v.showFrames || !v.lineBatch) return { count: 0, origins: [] };
        const a = v.lineBatch.pos.array, o = v.frameOffset * 6, origins = [];
        for (let i = 0; i < v.frameCount; i++) origins.push([a[o + i * 18], a[o + i * 18 + 1], a[o + i * 18 + 2]]);
        return { count: v.frameCount, origins };
      },
      /** The k-th drawn closest-point line: its pair, distance (of the frame drawn), end points, RGBA colour. */
      pairLine: (k) => {
        const v = app.view;
        if (k >= v.pairCount) return null;
        const g = v.pairLines.geometry.attributes, p = g.position.array, c = g.color.array;
        const i = v.pairSlot[k], sp = v.lastState?.pairs?.find((x) => x.i === i);
        return { pair: i, d: sp ? sp.d : null, a: [...p.slice(k * 6, k * 6 + 3)], b: [...p.slice(k * 6 + 3, k * 6 + 6)], rgba: [...c.slice(k * 8, k * 8 + 4)] };
      },
      /** RGB tint of capsule i (its instance colour). */
      capsuleColor: (i) => app.view.capsuleColor(i),
      /** The headset session (web/src/xr.js): presenting, clutch state and last target per hand, haptic pulses. */
      xr: () => app.xr.status(),
      /** The haptic actuator of a hand's controller in the session (for a test's spy), or null. */
      xrActuator: (side) => app.xr.hands[side]?.input?.gamepad?.hapticActuators?.[0] ?? null,
      /** Series and reference lines of the live plots. */
      plots: () => Object.fromEntries(Object.entries(app.plots).map(([k, p]) => [k, {
        series: [...p.series.values()].map((s) => ({ name: s.name, size: s.size, last: s.last })), refs: p.refs.map((r) => r.label) }])),
      objectCount: () => app.view.objects.size,
      /** Page coordinates of the middle of the k-th drawn closest-point line, and its pair index. */
      pairLineScreen: (k) => {
        const v = app.view, a = v.pairLines.geometry.attributes.position.array;
        if (k >= v.pairCount) return null;
        const mid = { x: (a[k * 6] + a[k * 6 + 3]) / 2, y: (a[k * 6 + 1] + a[k * 6 + 4]) / 2, z: (a[k * 6 + 2] + a[k * 6 + 5]) / 2 };
        return { ...v.screenOf(mid), pair: v.pairSlot[k] };
      },
      /** Page coordinates of a pair's cell in the collision matrix (scrolled into view first). */
      matrixCell: (i) => { app.matrix.canvas.scrollIntoView({ block: 'center' }); return app.matrix.cellScreen(i); },
      stackNames: () => [...document.querySelectorAll('#stack .level')].map((l) => [...l.querySelectorAll('.task')].map((t) => t.dataset.task)),
      /** n synchronous renders: mean ms of JS submission, and of waiting for the GPU process to
       *  finish drawing them (a 1-pixel readPixels; with SwiftShader: the WebGL rasterisation). */
      renderCost: (n = 30) => {
        const v = app.view, gl = v.renderer.getContext(), px = new Uint8Array(4);
        gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
        let submit = 0, wait = 0;
        for (let k = 0; k < n; k++) {
          const t0 = performance.now();
          v.render();
          const t1 = performance.now();
          gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
          submit += t1 - t0;
          wait += performance.now() - t1;
        }
        return { submitMs: submit / n, gpuMs: wait / n, width: gl.drawingBufferWidth, height: gl.drawingBufferHeight };
      },
      /** The page's own cost (web/src/perf.js): per-frame JS work, frame intervals, all app JS. */
      perf: () => ({ fps: app.fps, ...app.perfMeter.stats(), calls: app.view.renderer.info.render.calls,
        triangles: app.view.renderer.info.render.triangles, lines: app.view.renderer.info.render.lines, rafs: app.rafs,
        pixelRatio: app.view.pixelRatio, software: app.view.softwareGl,
        geometries: app.view.renderer.info.memory.geometries, textures: app.view.renderer.info.memory.textures,
        programs: app.view.renderer.info.programs?.length ?? 0, heap: performance.memory ? performance.memory.usedJSHeapSize : null }),
    });
  }
}

/** View settings from the page's query: ?pixelRatio=0.5 fixes the render resolution (no dynamic
 *  resolution), ?antialias=1 forces MSAA on, ?alpha=1 makes the canvas translucent (three's
 *  default), ?continuous=1 renders every animation frame even when nothing changed (for measuring
 *  the frame rate; docs/dashboard.md). */
function viewOptions(q) {
  const pr = Number(q.get('pixelRatio'));
  return {
    pixelRatio: pr > 0 && pr <= 4 ? pr : null,
    antialias: q.has('antialias') ? q.get('antialias') === '1' : null,
    alpha: q.get('alpha') === '1',
    continuous: q.get('continuous') === '1',
  };
}

/** A robot_fault event in words: "tracking error at arm_left_2_joint (31.2 mrad)". */
function faultText(ev) {
  const cause = String(ev.cause || 'fault').replace(/_/g, ' ');
  if (!ev.joint) return cause;
  return `${cause} at ${ev.joint}${Number.isFinite(ev.value) ? ` (${ev.cause === 'tracking_error' ? `${(ev.value * 1e3).toFixed(1)} mrad` : `${ev.value.toFixed(3)} rad`})` : ''}`;
}

function round(x) { return Math.round(x * 1e5) / 1e5; }
function quat(q) { return [round(q.x), round(q.y), round(q.z), round(q.w)]; }
function pairRef(p, state) {
  if (p.b != null) return { a: p.a, b: p.b };
  // object pair: (capsule, object name); the slot's current object comes from the state frame
  const name = state?.objects?.find((o) => o.slot === p.object_slot)?.name ?? p.name.split('|')[1];
  return { a: p.a, b: name };
}

window.addEventListener('error', (e) => console.error('dashboard error:', e.message));
new App();
