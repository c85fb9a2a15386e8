// The dashboard in a headset (WebXR immersive-vr, three.js's WebXRManager): the same scene, seen
// at a settable scale and placement, with controllers or tracked hands as clutched teleoperation
// inputs (docs/xr.md).
//
// Clutch: while a controller's grip (or a hand's pinch) is held, that hand's target follows the
// controller's motion relative to the pose where the grip closed, times the motion scale; on
// release the target holds; a new grip starts from the held target, so nothing jumps. Lost
// tracking (no pose, or an emulated position), the session ending or the page hidden drop every
// clutch (it stays open until the grip is opened and closed again): the targets hold and, with
// nothing engaged, the lease is not renewed, so the robot holds too. A and X pressed together
// (one face button on each controller) engage the e-stop (released on the desktop page only). The
// analog trigger is that hand's gripper command (0 open … 1 closed; the server drives the
// scenario's gripper joints or broadcasts it as an event).
import * as THREE from 'three';

const SEND_PERIOD = 40; // ms between set_targets of one hand (25 Hz, as the desktop gizmos)
const HAPTIC_PERIOD = 100; // ms between haptic pulses of one controller
const GRIPPER_PERIOD = 50; // ms between gripper commands of one hand (20 Hz), only when the value changed
const GRIPPER_STEP = 0.01; // the trigger value is sent rounded to this step (1/GRIPPER_STEP an integer)
const ESTOP_BUTTON = 4; // xr-standard: the primary face button (A on the right controller, X on the left)
const PINCH_ON = 0.015, PINCH_OFF = 0.03; // thumb-tip ↔ index-tip distance [m] (hysteresis)
const SIDES = ['left', 'right'];

/** Options (the query of the page): xrScale — the robot appears this many times its size;
 *  xrMotion — target motion per controller motion; xrPlace — 'front' (the robot 1.2 m in front of
 *  the operator, facing them) or 'inside' (the operator stands in the robot's base frame, facing
 *  along its x axis); xrGaze=1 — the head drives the gaze task from the start (a thumbstick press
 *  toggles it). */
export function xrOptions(q) {
  const num = (k, d) => { const v = Number(q.get(k)); return v > 0 && v < 100 ? v : d; };
  return { scale: num('xrScale', 1), motion: num('xrMotion', 1), place: q.get('xrPlace') === 'inside' ? 'inside' : 'front',
    gaze: q.get('xrGaze') === '1' };
}

export class XrTeleop {
  constructor(app, options) {
    this.app = app;
    this.options = options;
    this.session = null;
    this.hands = Object.fromEntries(SIDES.map((s) => [s, this.freshHand(s)]));
    this.rig = new THREE.Group(); // the operator's reference space, placed in the robot's (z-up) world
    this.rig.name = 'xr-rig';
    this.camera = new THREE.PerspectiveCamera(70, 1, 0.02, 50);
    this.rig.add(this.camera);
    this.place();
    this.tmp = { p: new THREE.Vector3(), q: new THREE.Quaternion(), d: new THREE.Vector3() };
    this.estopSent = false;
    this.gaze = !!options.gaze; // the head pose drives the gaze task
    this.gazeSent = 0;
    this.gazePoint = null;
    this.stickDown = false;
    this.pulses = 0;
    this.frames = 0; // XR animation frames
    this.sources = 0; // input sources of the last frame
    this.button = document.getElementById('btn-xr');
    this.onFrame = (t, frame) => this.frame(t, frame);
    const drop = () => this.dropAll('the page is hidden');
    document.addEventListener('visibilitychange', () => { if (document.hidden) drop(); });
    window.addEventListener('blur', drop);
    if (this.button) this.button.addEventListener('click', () => (this.session ? this.session.end() : this.enter()));
    this.probe();
  }

  freshHand(side) {
    return { side, engaged: false, tracked: false, p0: new THREE.Vector3(), q0: new THREE.Quaternion(), t0: null, target: null,
      lastSend: 0, lastPulse: 0, pinched: false, blocked: false, task: null, input: null,
      gripper: null, gripperSent: 0, gripperCommands: 0 };
  }

  async probe() {
    const ok = !!(navigator.xr && await navigator.xr.isSessionSupported('immersive-vr').catch(() => false));
    this.supported = ok;
    if (this.button) {
      this.button.hidden = !ok;
      this.button.disabled = !ok;
    }
  }

  /** The rig: reference space (y up, −z forward) → robot world (z up), scaled and placed. */
  place() {
    const { scale, place } = this.options;
    const up = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), Math.PI / 2); // y → z
    const yaw = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0, 1), place === 'inside' ? -Math.PI / 2 : Math.PI / 2);
    this.rig.quaternion.copy(yaw).multiply(up);
    this.rig.position.set(place === 'inside' ? 0 : 1.2 / scale, 0, 0);
    this.rig.scale.setScalar(1 / scale);
    this.rig.updateMatrixWorld(true);
    this.axes = new THREE.Matrix4().makeRotationFromQuaternion(this.rig.quaternion); // motion: rotation only
  }

  setOptions(o) { Object.assign(this.options, o); this.place(); }

  get presenting() { return !!this.session; }

  async enter() {
    if (this.session || !navigator.xr) return;
    const view = this.app.view;
    const session = await navigator.xr.requestSession('immersive-vr', { optionalFeatures: ['local-floor', 'hand-tracking'] });
    this.session = session;
    view.scene.add(this.rig);
    view.renderer.xr.enabled = true;
    view.renderer.xr.setReferenceSpaceType('local-floor');
    session.addEventListener('end', () => this.onEnd());
    session.addEventListener('visibilitychange', () => { if (session.visibilityState !== 'visible') this.dropAll('the headset view is hidden'); });
    // A ball at each controller's grip (three moves it and hides it without a pose): grey while
    // open, yellow while engaged.
    if (!this.grips) {
      const geometry = new THREE.SphereGeometry(0.025, 16, 12);
      this.grips = [0, 1].map((i) => {
        const grip = view.renderer.xr.getControllerGrip(i);
        const ball = new THREE.Mesh(geometry, new THREE.MeshBasicMaterial({ color: 0x9aa4b2 }));
        grip.add(ball);
        grip.addEventListener('connected', (e) => { grip.userData.side = e.data.handedness; });
        grip.addEventListener('disconnected', () => { grip.userData.side = null; });
        this.rig.add(grip);
        return { grip, ball };
      });
    }
    await view.renderer.xr.setSession(session);
    view.renderer.setAnimationLoop(this.onFrame);
    if (this.button) this.button.textContent = 'Exit VR';
    this.app.logEvent('immersive session started (grip or pinch = clutch, trigger = gripper, A + X = e-stop)');
  }

  onEnd() {
    this.dropAll('the immersive session ended');
    const view = this.app.view;
    view.renderer.setAnimationLoop(null);
    view.renderer.xr.enabled = false;
    view.scene.remove(this.rig);
    this.session = null;
    this.estopSent = false;
    for (const h of Object.values(this.hands)) h.gripper = null;
    if (this.button) this.button.textContent = 'Enter VR';
    view.resize?.();
    view.invalidate();
  }

  /** Every clutch opens: the targets hold where they are. */
  dropAll(why) {
    if (this.gaze) this.app.logEvent(`XR head gaze off: ${why}`);
    this.gaze = false;
    for (const h of Object.values(this.hands)) {
      if (h.engaged) this.app.logEvent(`XR ${h.side} clutch released: ${why}`);
      if (h.engaged) h.blocked = true; // until the grip opens
      h.engaged = false;
    }
  }

  /** The position task driven by a hand: the first position/pose target whose task names the side. */
  taskFor(side) {
    for (const h of this.app.view.targets.values())
      if ((h.kind === 'position' || h.kind === 'pose') && !h.point && h.task.includes(side)) return h;
    return null;
  }

  frame(t, frame) {
    const app = this.app, view = app.view;
    this.frames++;
    if (app.stateDirty && app.model) {
      app.stateDirty = false;
      view.applyState(app.state);
    }
    if (frame) this.input(frame, performance.now());
    for (const { grip, ball } of this.grips) ball.material.color.setHex(this.hands[grip.userData.side]?.engaged ? 0xf5c542 : 0x9aa4b2);
    view.renderer.render(view.scene, this.camera);
  }

  input(frame, now) {
    const ref = this.app.view.renderer.xr.getReferenceSpace();
    const seen = new Set();
    let estopButtons = 0, stick = false;
    this.sources = frame.session.inputSources.length;
    for (const src of frame.session.inputSources) {
      const side = src.handedness;
      if (side !== 'left' && side !== 'right') continue;
      seen.add(side);
      const h = this.hands[side];
      h.input = src;
      let pose = null, grip = false;
      if (src.hand) {
        const wrist = src.hand.get('wrist'), thumb = src.hand.get('thumb-tip'), index = src.hand.get('index-finger-tip');
        pose = wrist && frame.getJointPose(wrist, ref);
        const a = thumb && frame.getJointPose(thumb, ref), b = index && frame.getJointPose(index, ref);
        if (a && b) {
          const d = Math.hypot(a.transform.position.x - b.transform.position.x, a.transform.position.y - b.transform.position.y,
            a.transform.position.z - b.transform.position.z);
          h.pinched = h.pinched ? d < PINCH_OFF : d < PINCH_ON;
        } else h.pinched = false;
        grip = h.pinched;
      } else {
        const space = src.gripSpace || src.targetRaySpace;
        pose = space && frame.getPose(space, ref);
        const b = src.gamepad?.buttons;
        grip = !!(b && b[1] && b[1].value > 0.5);
        if (b && b[ESTOP_BUTTON] && b[ESTOP_BUTTON].pressed) estopButtons++;
        if (b && b[3] && b[3].pressed) stick = true;
      }
      this.drive(h, pose, grip, now);
      if (!src.hand && src.gamepad?.buttons?.[0]) this.gripper(h, src.gamepad.buttons[0].value, now);
    }
    for (const side of SIDES) if (!seen.has(side)) this.drive(this.hands[side], null, false, now);
    // A and X together: the e-stop (once per press).
    if (estopButtons === 2 && !this.estopSent) {
      this.estopSent = true;
      this.dropAll('e-stop');
      this.app.estop();
    } else if (estopButtons < 2) this.estopSent = false;
    // A thumbstick press toggles the head gaze.
    if (stick && !this.stickDown) {
      this.gaze = !this.gaze;
      this.app.logEvent(`XR head gaze ${this.gaze ? 'on' : 'off'}`);
    }
    this.stickDown = stick;
    this.headGaze(frame, ref, now);
    // The lease: renewed by the frame loop while a hand is engaged (set_targets renew it too).
    const engaged = SIDES.some((s) => this.hands[s].engaged);
    if (engaged && this.app.isOperator()) this.app.renewLease(now);
  }

  drive(h, pose, grip, now) {
    const tracked = !!pose && !pose.emulatedPosition;
    h.tracked = tracked;
    const app = this.app;
    if (!grip) h.blocked = false;
    if (!grip || !tracked || h.blocked || !app.isOperator() || app.state?.estop) {
      if (h.engaged && !tracked) app.logEvent(`XR ${h.side} clutch released: tracking lost`);
      if (h.engaged) h.blocked = grip; // a dropped clutch needs the grip opened and closed again
      h.engaged = false;
      return;
    }
    const { p, q, d } = this.tmp;
    const tp = pose.transform.position, tq = pose.transform.orientation;
    p.set(tp.x, tp.y, tp.z);
    q.set(tq.x, tq.y, tq.z, tq.w);
    if (!h.engaged) {
      const handle = this.taskFor(h.side);
      if (!handle) return;
      const st = app.state?.targets?.[handle.task];
      const from = h.target && h.task === handle.task ? h.target : st?.position;
      if (!from) return;
      h.engaged = true;
      h.task = handle.task;
      h.kind = handle.kind;
      h.p0.copy(p);
      h.q0.copy(q);
      h.t0 = [...from];
      const o = st?.orientation;
      h.o0 = o ? new THREE.Quaternion(o[0], o[1], o[2], o[3]) : null;
      h.target = [...from];
      h.lastSend = 0;
    }
    // Target = held target + motion scale × (controller motion since the grip, in robot axes).
    d.copy(p).sub(h.p0).applyMatrix4(this.axes).multiplyScalar(this.options.motion);
    h.target = [h.t0[0] + d.x, h.t0[1] + d.y, h.t0[2] + d.z];
    if (now - h.lastSend >= SEND_PERIOD) {
      h.lastSend = now;
      const spec = { position: h.target.map(round) };
      if (h.kind === 'pose' && h.o0) {
        // The controller's rotation since the grip, expressed in robot axes, applied to the held orientation.
        const rel = q.clone().multiply(h.q0.clone().invert());
        const r = this.rig.quaternion;
        const world = r.clone().multiply(rel).multiply(r.clone().invert()).multiply(h.o0);
        spec.orientation = [world.x, world.y, world.z, world.w].map(round);
      }
      app.sendXrTarget(h.task, spec, now);
    }
    this.haptics(h, now);
  }

  /** The trigger's analog value as that hand's gripper command: sent when it changed (rounded to
   *  GRIPPER_STEP), at most every GRIPPER_PERIOD, while the controller is tracked, the page is
   *  the operator and no e-stop holds; the last value always goes out once the period allows. */
  gripper(h, raw, now) {
    const app = this.app;
    if (!h.tracked || document.hidden || !app.isOperator() || app.state?.estop) return;
    const value = Math.min(1, Math.max(0, Math.round(raw / GRIPPER_STEP) / Math.round(1 / GRIPPER_STEP)));
    // The first value seen is the baseline, not a command: entering VR never opens a closed gripper.
    if (h.gripper == null) h.gripper = value;
    if (value === h.gripper || now - h.gripperSent < GRIPPER_PERIOD) return;
    const task = this.taskFor(h.side)?.task;
    if (!task) return;
    h.gripper = value;
    h.gripperSent = now;
    h.gripperCommands++;
    app.sendGripper(task, value);
  }

  /** With the head gaze on: the gaze task's point 2 m (in the headset's metres) ahead of the
   *  head, in the robot's world, sent at the hands' rate; nothing without a tracked head pose. */
  headGaze(frame, ref, now) {
    const app = this.app;
    if (!this.gaze || !app.isOperator() || app.state?.estop || now - this.gazeSent < SEND_PERIOD) return;
    const viewer = frame.getViewerPose(ref);
    if (!viewer || viewer.emulatedPosition) return;
    let task = null;
    for (const h of app.view.targets.values()) if (h.kind === 'gaze') { task = h.task; break; }
    if (!task) return;
    const head = new THREE.Matrix4().fromArray(viewer.transform.matrix);
    const p = new THREE.Vector3(0, 0, -2).applyMatrix4(head).applyMatrix4(this.rig.matrixWorld);
    this.gazeSent = now;
    this.gazePoint = [p.x, p.y, p.z].map(round);
    app.sendXrTarget(task, { point: this.gazePoint }, now);
  }

  /** A pulse rising from 0 at d_i to 1 at d_s for the nearest pair with a capsule of this side. */
  haptics(h, now) {
    const act = h.input?.gamepad?.hapticActuators?.[0];
    const s = this.app.state, pairs = this.app.pairByIndex;
    if (!act || !s?.pairs || !pairs || now - h.lastPulse < HAPTIC_PERIOD) return;
    let strength = 0;
    for (const sp of s.pairs) {
      const p = pairs.get(sp.i);
      if (!p || sp.d == null || !(p.d_i > p.d_s)) continue;
      if (!String(p.a).includes(h.side) && !String(p.b ?? '').includes(h.side)) continue;
      strength = Math.max(strength, Math.min(1, Math.max(0, (p.d_i - sp.d) / (p.d_i - p.d_s))));
    }
    if (strength <= 0) return;
    h.lastPulse = now;
    this.pulses++;
    act.pulse(strength, HAPTIC_PERIOD).catch(() => {});
  }

  /** For tests and the status line. */
  status() {
    return {
      supported: !!this.supported, presenting: this.presenting, frames: this.frames, sources: this.sources, pulses: this.pulses,
      gaze: this.gaze, gazePoint: this.gazePoint,
      grips: (this.grips || []).filter((g) => g.grip.visible).map((g) => g.grip.userData.side), options: { ...this.options },
      hands: Object.fromEntries(SIDES.map((s) => {
        const h = this.hands[s];
        return [s, { engaged: h.engaged, tracked: h.tracked, task: h.task, target: h.target && [...h.target], gripper: h.gripper,
          gripperCommands: h.gripperCommands }];
      })),
    };
  }
}

function round(x) { return Math.round(x * 1e5) / 1e5; }
