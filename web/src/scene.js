// The 3-D view: capsules (instanced, transparent, tinted by their closest distance), closest-point
// lines of every evaluated pair, external objects, targets with TransformControls gizmos, link
// frames, a skeleton overlay. World frame is z-up.
//
// Nothing here allocates per frame: every buffer is sized from the model once (setModel) and then
// refilled in place. Drawing is batched (batches.js): all capsule-like shapes in one instanced draw,
// boxes in another, all lines in one — draw calls, triangles and shaded pixels are what a software
// rasteriser (no GPU) pays for.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { TransformControls } from 'three/addons/controls/TransformControls.js';
import { distanceColor, NEUTRAL } from './colors.js';
import { solidMaterial, lineMaterial, floorGrid, unitCapsuleGeometry, unitBoxGeometry, SolidBatch, LineBatch } from './batches.js';
import { ResolutionGovernor } from './resolution.js';
import { pairLabel, cm } from './names.js';
import { RobotMeshes } from './robot_meshes.js';
import { linkPoses } from './kinematics.js';

const Y = new THREE.Vector3(0, 1, 0);
const MAX_SKELETON_JOINTS = 64;
const MAX_SKELETON_BONES = 64;
const MAX_TARGET_HANDLES = 16;
const MAX_DASHES = 24; // per dashed target line (longer lines get longer dashes)
const DASH = 0.02, GAP = 0.015;
const lin = (hex) => new THREE.Color(hex); // three's colours are linear (from sRGB hex)
const AXIS_COLOR = lin(0x8fb3d9), OBJECT_COLOR = lin(0xb58cff), STALE_COLOR = lin(0x777777);
const TARGET_COLOR = lin(0xffd166), CURRENT_COLOR = lin(0x5eb1ff);
const FRAME_RGB = [[1, 0.3, 0.3], [0.3, 1, 0.4], [0.35, 0.55, 1]];
const ORIGIN = [0, 0, 0], WORLD_AXES = [[0.25, 0, 0], [0, 0.25, 0], [0, 0, 0.25]];
const TARGET_RADIUS = 0.018;
const LOCKED_COLOR = lin(0x9aa3ad);
const GHOST_COLOR = lin(0x8fdcff);
const DISTANCE_LABELS = 3; // the nearest pairs labelled with their distance (option "distances")
const LABEL_GAP = 2; // px between labels moved apart
const STACKED_PX = 48; // targets closer than this on screen share one gizmo (the focused one's)
// three's capsule and our unit capsule lie along y; capsule objects along their z
const Y_TO_Z = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), Math.PI / 2);

export class SceneView extends EventTarget {
  /** opts: pixelRatio (fixed; no dynamic resolution), antialias, alpha (a translucent canvas, as
   *  three makes it by default; for comparisons), continuous (render every animation frame, not
   *  only when something changed) — see viewOptions in main.js. */
  constructor(container, opts = {}) {
    super();
    this.container = container;
    // Software rasterisers (SwiftShader, llvmpipe: no GPU, headless) pay dearly for MSAA.
    this.softwareGl = isSoftwareGl();
    const antialias = opts.antialias ?? !this.softwareGl;
    // An opaque canvas (three always asks for alpha): the compositor need not blend it over the page.
    const canvas = document.createElement('canvas');
    const context = canvas.getContext('webgl2', { alpha: !!opts.alpha, antialias, depth: true, stencil: false,
      premultipliedAlpha: true, preserveDrawingBuffer: false, powerPreference: 'high-performance' });
    this.renderer = new THREE.WebGLRenderer({ canvas, context: context || undefined, antialias });
    this.fixedPixelRatio = opts.pixelRatio || null;
    this.maxPixelRatio = this.fixedPixelRatio || Math.min(window.devicePixelRatio || 1, this.softwareGl ? 1 : 2);
    this.pixelRatio = this.maxPixelRatio;
    // Dynamic resolution goes down to this (a software rasteriser pays per pixel).
    this.minPixelRatio = this.softwareGl ? 0.5 : 0.75;
    this.governor = new ResolutionGovernor({ max: this.maxPixelRatio, min: this.minPixelRatio });
    this.continuous = !!opts.continuous;
    this.needsRender = true; // something changed since the last render (see invalidate)
    this.renders = 0;
    this.renderer.setPixelRatio(this.pixelRatio);
    this.renderer.setClearColor(0x0f141b, 1);
    container.appendChild(this.renderer.domElement);
    this.canvas = this.renderer.domElement;

    this.scene = new THREE.Scene();
    this.scene.fog = new THREE.Fog(0x0f141b, 6, 14);
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.02, 50);
    this.camera.up.set(0, 0, 1);
    this.orbit = new OrbitControls(this.camera, this.canvas);
    this.resetCamera();
    this.orbit.enableDamping = true;
    this.orbit.dampingFactor = 0.12;
    this.orbit.update();
    this.orbit.addEventListener('change', () => this.invalidate());

    // Floor: a grid in the xy plane (the world axes at the origin are in the line batch).
    // Drawn first, under everything: it need not write depth, and the fog hardly reaches it (it
    // starts 6 m from the camera); both would cost per pixel in a software rasteriser.
    const grid = floorGrid(6, 30, 0x3a4a5c, 0x223040, 0.8);
    grid.name = 'grid';
    this.scene.add(grid);
    this.staticDisposables = [grid.geometry, grid.material];

    // Shared geometries and the solids' material: lit per vertex by a sky/ground hemisphere and a
    // sun (the lights three's Lambert material used here before, at the same intensities).
    this.solidMat = solidMaterial({ sky: [0xdde8ff, 1.6], ground: [0x202830, 1.6], sun: [0xffffff, 1.8], sunDir: [2, -3, 5], fog: this.scene.fog });
    // 10 sides, 3 rings per half: 120 triangles. SwiftShader rasterises in batches of up to 128
    // triangles per instance, and a batch costs about the same however few pixels it covers: 12
    // sides (144 triangles, two batches) took 60 % longer.
    this.capsuleGeom = unitCapsuleGeometry(10, 3);
    this.boxGeom = unitBoxGeometry();

    this.model = null;
    this.solids = null;   // capsules, then object spheres/capsules, then target and current balls
    this.boxes = null;    // box objects
    this.lineBatch = null; // closest-point lines, world axes, capsule centre lines, link frames, target dashes
    this.pairLines = null; // the line batch's LineSegments (its first pairCount segments are the pairs)
    this.witness = null;
    this.drawnCapsules = 0;
    this.solidBase = 0;   // solids filled by the state (targets follow at render)
    this.lineBase = 0;    // lines filled by the state (target dashes follow at render)
    this.frameOffset = 0; // first link-frame segment in the line batch
    this.frameCount = 0;
    this.objects = new Map(); // name -> {shape, stale}
    this.targets = new Map(); // key -> handle (see ensureTarget)
    this.activeDrag = null;
    this.showFrames = false;
    this.showFarPairs = true;
    this.gizmoMode = 'translate';
    this.pairCount = 0;
    this.lastState = null;
    this.hoverPair = -1;
    this.capsuleMin = new Float32Array(0);
    this.locked = false; // targets locked (e-stop)
    this.showDistances = false;
    this.nearest = new Int32Array(DISTANCE_LABELS).fill(-1); // draw slots of the nearest pairs
    this.distLabels = [];
    for (let k = 0; k < DISTANCE_LABELS; k++) {
      const el = document.createElement('div');
      el.className = 'dist-label';
      el.hidden = true;
      container.appendChild(el);
      this.distLabels.push({ el, slot: -1, text: '', w: 0, h: 0, x: 0, y: 0, shown: false });
    }
    this.placed = []; // label rectangles of the current render (reused)
    this.focusKey = null; // the target whose gizmo shows where targets stack (its label was clicked)
    this.shownGizmos = []; // (reused) handles whose gizmo shows, for the stacking check

    this.tooltip = document.createElement('div');
    this.tooltip.className = 'tooltip';
    this.tooltip.hidden = true;
    container.appendChild(this.tooltip);

    // The robot's visual meshes (robot_meshes.js) and the commanded robot's ghost.
    this.robot = new RobotMeshes(this.scene, opts.base || '', { onChange: () => this.invalidate(), onNote: opts.onNote });
    this.showCapsules = true;
    this.showGhost = true;
    this.ghostPoses = [];
    this.ghostQ = null;
    this.ghostDrawn = false;
    this.ghostOffset = 0; // largest distance between a ghost link and its measured pose [m]

    this.buildSkeleton();
    this.resize();
    new ResizeObserver(() => this.resize()).observe(container);
    this.canvas.addEventListener('pointermove', (e) => this.onPointerMove(e));
    this.canvas.addEventListener('pointerleave', () => { this.tooltip.hidden = true; this.hoverPair = -1; });

    this.tmpV = new THREE.Vector3();
    this.tmpV2 = new THREE.Vector3();
    this.tmpQ = new THREE.Quaternion();
    this.tmpM = new THREE.Matrix4();
    this.tmpS = new THREE.Vector3();
    this.tmpC = new THREE.Color();
    this.rgb = [0, 0, 0];
  }

  /** The default view (made for the bundled humanoid's chest), or, for a robot elsewhere or of
   *  another size, the same direction framing its capsules (fitFrame). */
  resetCamera() {
    this.camera.position.set(1.6, -1.15, 1.5);
    this.orbit.target.set(0.15, 0, 1.0);
    const f = this.frameFit;
    if (f) {
      const d = this.tmpFit || (this.tmpFit = new THREE.Vector3());
      d.subVectors(this.camera.position, this.orbit.target).normalize();
      this.orbit.target.set(f[0], f[1], f[2]);
      this.camera.position.copy(this.orbit.target).addScaledVector(d, f[3]);
    }
    this.orbit.update();
    this.invalidate();
  }

  /** Once per model, from the first frame's capsules: where the default view would not frame the
   *  robot (its centre 25 cm or more from the default target, or a size far from the bundled
   *  robot's), the view is fitted to it. */
  fitFrame(caps) {
    if (this.fitted || !caps.length) return;
    this.fitted = true;
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (const c of caps) for (let e = 0; e < 2; e++) for (let k = 0; k < 3; k++) {
      lo[k] = Math.min(lo[k], c[3 * e + k] - c[6]); hi[k] = Math.max(hi[k], c[3 * e + k] + c[6]);
    }
    const ctr = [0, 1, 2].map((k) => (lo[k] + hi[k]) / 2);
    const radius = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2;
    const off = Math.hypot(ctr[0] - 0.15, ctr[1], ctr[2] - 1.0);
    if (off < 0.25 && radius > 0.5 && radius < 1.2) return;
    const dist = Math.max(0.4, radius / Math.sin((this.camera.fov / 2) * Math.PI / 180)) * 0.95;
    this.frameFit = [ctr[0], ctr[1], ctr[2], dist];
    this.resetCamera();
  }

  /** Dynamic resolution (resolution.js): called about once a second with the frame rate (renders
   *  per second) and whether (nearly) every animation frame had something to render. */
  adaptResolution(fps, busy = true) {
    if (this.fixedPixelRatio) return;
    const pr = this.governor.update(performance.now(), fps, busy);
    if (pr !== this.pixelRatio) {
      this.pixelRatio = pr;
      this.renderer.setPixelRatio(pr);
      this.resize();
    }
  }

  resize() {
    if (this.renderer.xr.isPresenting) return; // the headset sizes the buffers (web/src/xr.js)
    const w = Math.max(1, this.container.clientWidth), h = Math.max(1, this.container.clientHeight);
    this.width = w;
    this.height = h;
    this.renderer.setSize(w, h, false);
    this.canvas.style.width = w + 'px';
    this.canvas.style.height = h + 'px';
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    // The view's own controls, which labels keep clear of (they only move when the view resizes).
    const box = this.container.getBoundingClientRect();
    this.chrome = [...this.container.querySelectorAll('.view-toolbar, .view-foot')].map((el) => {
      const r = el.getBoundingClientRect();
      return { x: r.left - box.left, y: r.top - box.top, w: r.width, h: r.height };
    });
    this.invalidate();
  }

  // ---------------------------------------------------------------- model (sizes every pool once)
  setModel(model) {
    const samePools = this.model && this.model.capsules.length === model.capsules.length &&
      this.model.pairs.length === model.pairs.length;
    this.model = model;
    this.invalidate();
    this.pairIndex = new Map(model.pairs.map((p) => [p.index, p]));
    this.capsuleIndex = new Map(model.capsules.map((c, i) => [c.name, i]));
    // Per pair: capsule indices of its two sides (-1 for an object side).
    this.pairA = new Int32Array(model.pairs.length);
    this.pairB = new Int32Array(model.pairs.length);
    for (const p of model.pairs) {
      this.pairA[p.index] = this.capsuleIndex.get(p.a) ?? -1;
      this.pairB[p.index] = p.b == null ? -1 : (this.capsuleIndex.get(p.b) ?? -1);
    }
    const linkIndex = new Map(model.links.map((l, i) => [l.name, i]));
    this.capsuleLink = Int32Array.from(model.capsules, (c) => linkIndex.get(c.link) ?? 0);
    this.robot.setModel(model);
    if (this.fittedRobot !== model.robot) { this.fittedRobot = model.robot; this.fitted = false; this.frameFit = null; }
    if (samePools) return; // only parameters changed: the pools stay
    this.disposeModelObjects();
    const n = model.capsules.length;
    this.capsuleMin = new Float32Array(n);
    this.capsuleBand = new Float32Array(n);
    const slots = model.object_capacity || 0;

    // capsules, the ghost's capsules (a robot without visual meshes), objects, targets
    this.solids = new SolidBatch(this.capsuleGeom, this.solidMat, 2 * n + slots + 2 * MAX_TARGET_HANDLES);
    this.solids.mesh.renderOrder = 1;
    this.boxes = new SolidBatch(this.boxGeom, this.solidMat, Math.max(1, slots));
    this.boxes.mesh.renderOrder = 1;
    this.scene.add(this.solids.mesh, this.boxes.mesh);

    // Lines: one segment per model pair (drawn for the evaluated ones), the world axes, a centre
    // line per capsule, three per link frame, the dashes of the target lines.
    const m = model.pairs.length;
    this.lineBatch = new LineBatch(m + 3 + n + 3 * model.links.length + MAX_TARGET_HANDLES * MAX_DASHES);
    this.lineBatch.lines.renderOrder = 3;
    this.pairLines = this.lineBatch.lines;
    this.scene.add(this.pairLines);
    this.pairSlot = new Int32Array(m); // draw slot -> pair index (for hover)

    // Witness points: the two ends of every drawn closest-point line.
    const wg = new THREE.BufferGeometry();
    wg.setAttribute('position', new THREE.BufferAttribute(new Float32Array(m * 6), 3).setUsage(THREE.DynamicDrawUsage));
    wg.setAttribute('color', new THREE.BufferAttribute(new Float32Array(m * 8), 4).setUsage(THREE.DynamicDrawUsage));
    wg.setDrawRange(0, 0);
    const pts = new THREE.Points(wg, lineMaterial({ pointSize: 5 }));
    pts.frustumCulled = false;
    pts.renderOrder = 3;
    pts.visible = false;
    this.scene.add(pts);
    this.witness = pts;
  }

  disposeModelObjects() {
    for (const b of [this.solids, this.boxes]) {
      if (b) { this.scene.remove(b.mesh); b.dispose(); }
    }
    if (this.lineBatch) { this.scene.remove(this.lineBatch.lines); this.lineBatch.dispose(); }
    if (this.witness) { this.scene.remove(this.witness); this.witness.geometry.dispose(); this.witness.material.dispose(); }
    this.solids = this.boxes = this.lineBatch = this.pairLines = this.witness = null;
  }

  // ---------------------------------------------------------------- state (per received frame)
  applyState(s) {
    this.lastState = s;
    this.invalidate();
    if (!this.model || !this.solids) return;
    const caps = s.capsules || [];
    const n = Math.min(caps.length, this.model.capsules.length);
    const min = this.capsuleMin, minBand = this.capsuleBand;
    min.fill(Infinity);

    // Pair lines + per-capsule closest distance (relative to the pair's d_s/d_i).
    const pairs = s.pairs || [];
    const lines = this.lineBatch;
    lines.begin();
    const wpos = this.witness.geometry.attributes.position.array;
    const wcol = this.witness.geometry.attributes.color.array;
    const rgb = this.rgb;
    let k = 0;
    const capacity = this.pairSlot.length;
    this.nearest.fill(-1);
    this.nearestD = this.nearestD || new Float64Array(DISTANCE_LABELS);
    for (let j = 0; j < pairs.length && k < capacity; j++) {
      const p = pairs[j];
      const mp = this.pairIndex.get(p.i);
      if (!mp) continue;
      const band = distanceColor(p.d, mp.d_s, mp.d_i, rgb);
      // Relative closeness for tinting the capsules: < 0 inside d_s, 0..1 between d_s and d_i.
      const rel = mp.d_i > mp.d_s ? (p.d - mp.d_s) / (mp.d_i - mp.d_s) : p.d - mp.d_s;
      const ca = this.pairA[p.i], cb = this.pairB[p.i];
      if (ca >= 0 && rel < min[ca]) { min[ca] = rel; minBand[ca] = band; }
      if (cb >= 0 && rel < min[cb]) { min[cb] = rel; minBand[cb] = band; }
      if (band === 2 && !this.showFarPairs && p.i !== this.hoverPair) continue;
      lines.add(p.a, 0, p.b, 0, rgb[0], rgb[1], rgb[2], band === 0 ? 1 : band === 1 ? 0.95 : 0.5);
      this.rankNearest(k, p.d);
      const o = k * 6;
      wpos[o] = p.a[0]; wpos[o + 1] = p.a[1]; wpos[o + 2] = p.a[2];
      wpos[o + 3] = p.b[0]; wpos[o + 4] = p.b[1]; wpos[o + 5] = p.b[2];
      const c = k * 8;
      for (let v = 0; v < 2; v++) {
        wcol[c + 4 * v] = rgb[0]; wcol[c + 4 * v + 1] = rgb[1]; wcol[c + 4 * v + 2] = rgb[2];
        wcol[c + 4 * v + 3] = band === 2 ? 0.6 : 1;
      }
      this.pairSlot[k] = p.i;
      k++;
    }
    this.pairCount = k;
    const wg = this.witness.geometry;
    wg.setDrawRange(0, 2 * k);
    this.witness.visible = k > 0;
    markRange(wg.attributes.position, k * 6);
    markRange(wg.attributes.color, k * 8);
    for (let ax = 0; ax < 3; ax++) lines.add(ORIGIN, 0, WORLD_AXES[ax], 0, ax === 0 ? 1 : 0, ax === 1 ? 1 : 0, ax === 2 ? 1 : 0, 1);

    // Capsules: centred between a and b, the unit capsule (along y) turned onto b - a.
    const solids = this.solids;
    solids.begin();
    const q = this.tmpQ, a = this.tmpV, b = this.tmpV2, color = this.tmpC;
    for (let i = 0; i < n; i++) {
      const c = caps[i];
      const r = c[6];
      b.set(c[3] - c[0], c[4] - c[1], c[5] - c[2]);
      const len = b.length();
      if (len > 1e-9) b.multiplyScalar(1 / len); else b.set(0, 1, 0);
      q.setFromUnitVectors(Y, b);
      a.set(c[0] + c[3], c[1] + c[4], c[2] + c[5]).multiplyScalar(0.5);
      // tint
      const rel = min[i];
      if (rel === Infinity) color.setRGB(NEUTRAL[0], NEUTRAL[1], NEUTRAL[2]);
      else {
        const band = minBand[i];
        const tone = band === 2 ? 0.0 : Math.min(1, 1 - rel); // how strongly to tint
        distanceColor(rel, 0, 1, rgb);
        const w = band === 2 ? 0.25 : 0.55 + 0.45 * Math.max(0, tone);
        color.setRGB(NEUTRAL[0] + (rgb[0] - NEUTRAL[0]) * w, NEUTRAL[1] + (rgb[1] - NEUTRAL[1]) * w,
          NEUTRAL[2] + (rgb[2] - NEUTRAL[2]) * w);
      }
      if (!this.showCapsules) continue;
      solids.add(a, q, r, r, r, r > 0 ? len / 2 / r : 0, color.r, color.g, color.b, 0.42);
      lines.add(c, 0, c, 3, AXIS_COLOR.r, AXIS_COLOR.g, AXIS_COLOR.b, 0.35);
    }
    this.drawnCapsules = this.showCapsules ? n : 0;
    this.fitFrame(caps);
    this.stateApplied = true;
    this.robot.pose(s.links || []);
    this.applyGhost(s);

    this.frameOffset = lines.n;
    this.frameCount = 0;
    if (this.showFrames) this.addFrames(s);
    this.updateObjects(s.objects || []);
    this.solidBase = solids.n;
    this.lineBase = lines.n;
    this.updateTargets(s.targets || {});
    this.updateSkeleton(s.skeleton || null);
  }

  /** The commanded robot as a ghost, while the backend measures: at the command this frame's
   *  measurement answers (the previous tick's q_commanded = q − robot.tracking; docs/dashboard.md),
   *  drawn with the visual meshes, or as capsules for a robot without any. */
  applyGhost(s) {
    const r = s.robot;
    let q = null;
    if (this.showGhost && r && r.measured && s.q) {
      if (Array.isArray(r.tracking) && r.tracking.length === s.q.length) {
        const g = this.ghostQ && this.ghostQ.length === s.q.length ? this.ghostQ : (this.ghostQ = new Float64Array(s.q.length));
        for (let i = 0; i < g.length; i++) g[i] = s.q[i] - r.tracking[i];
        q = g;
      } else q = s.q_commanded || null;
    }
    const poses = this.ghostPoses;
    if (!q || !linkPoses(this.model, q, poses)) {
      this.ghostDrawn = false;
      this.robot.poseGhost(null);
      return;
    }
    this.ghostDrawn = true;
    let off = 0;
    const links = s.links || [];
    for (let i = 0; i < links.length && i < poses.length; i++) {
      off = Math.max(off, Math.hypot(poses[i][0] - links[i][0], poses[i][1] - links[i][1], poses[i][2] - links[i][2]));
    }
    this.ghostOffset = off;
    if (this.robot.hasGeometry()) { this.robot.poseGhost(poses); return; }
    this.robot.poseGhost(null);
    if (!this.showCapsules) return;
    // capsules: a and b of the model (link frame) at the ghost's link poses
    const solids = this.solids, a = this.tmpV, b = this.tmpV2, q4 = this.tmpQ, m = this.model.capsules;
    const w = this.tmpW || (this.tmpW = new THREE.Vector3());
    for (let i = 0; i < m.length; i++) {
      const p = poses[this.capsuleLink[i]], c = m[i];
      q4.set(p[3], p[4], p[5], p[6]);
      a.set(c.a[0], c.a[1], c.a[2]).applyQuaternion(q4).add(w.set(p[0], p[1], p[2]));
      b.set(c.b[0], c.b[1], c.b[2]).applyQuaternion(q4).add(w);
      w.subVectors(b, a);
      const len = w.length();
      if (len > 1e-9) w.multiplyScalar(1 / len); else w.set(0, 1, 0);
      q4.setFromUnitVectors(Y, w);
      a.add(b).multiplyScalar(0.5);
      solids.add(a, q4, c.radius, c.radius, c.radius, c.radius > 0 ? len / 2 / c.radius : 0, GHOST_COLOR.r, GHOST_COLOR.g, GHOST_COLOR.b, 0.16);
    }
  }

  setShowCapsules(on) {
    this.showCapsules = on;
    this.invalidate();
    if (this.lastState && this.solids) this.applyState(this.lastState);
  }

  setShowMeshes(on) {
    this.robot.setVisible(on);
    if (this.lastState && this.solids) this.applyState(this.lastState);
  }

  setShowGhost(on) {
    this.showGhost = on;
    this.invalidate();
    if (this.lastState && this.solids) this.applyState(this.lastState);
  }

  /** Largest |FK(q) − links| over the links of the last frame [m] (the dashboard's own forward
   *  kinematics against the server's; for the tests). */
  fkError() {
    const s = this.lastState;
    if (!s || !this.model) return null;
    const poses = [];
    if (!linkPoses(this.model, s.q, poses)) return null;
    let e = 0;
    for (let i = 0; i < poses.length; i++) for (let k = 0; k < 3; k++) e = Math.max(e, Math.abs(poses[i][k] - s.links[i][k]));
    return e;
  }

  /** Keeps the draw slots of the DISTANCE_LABELS smallest distances (insertion into a tiny list). */
  rankNearest(slot, d) {
    const n = this.nearest, nd = this.nearestD;
    for (let j = 0; j < n.length; j++) {
      if (n[j] < 0 || d < nd[j]) {
        for (let m = n.length - 1; m > j; m--) { n[m] = n[m - 1]; nd[m] = nd[m - 1]; }
        n[j] = slot; nd[j] = d;
        return;
      }
    }
  }

  setDistanceLabels(on) {
    this.showDistances = on;
    this.invalidate();
  }

  /** While the e-stop is engaged the targets are locked: no gizmo, grey balls, labels say so. */
  setLocked(on) {
    this.locked = on;
    if (on && this.activeDrag) { this.activeDrag.gizmo.dragging = false; this.orbit.enabled = true; }
    this.setGizmoEnabled(this.gizmosEnabled ?? true);
  }

  /** One RGB triad (x, y, z axes, 8 cm) per link pose of the state frame, into the line batch. */
  addFrames(s) {
    const poses = s.links || [];
    const count = Math.min(poses.length, this.model.links.length);
    const L = 0.08, v = this.tmpV, q = this.tmpQ, end = this.tmpEnd || (this.tmpEnd = [0, 0, 0]);
    for (let i = 0; i < count; i++) {
      const p = poses[i];
      q.set(p[3], p[4], p[5], p[6]);
      for (let ax = 0; ax < 3; ax++) {
        v.set(ax === 0 ? L : 0, ax === 1 ? L : 0, ax === 2 ? L : 0).applyQuaternion(q);
        end[0] = p[0] + v.x; end[1] = p[1] + v.y; end[2] = p[2] + v.z;
        const c = FRAME_RGB[ax];
        this.lineBatch.add(p, 0, end, 0, c[0], c[1], c[2], 1);
      }
    }
    this.frameCount = count;
  }

  setShowFrames(on) {
    this.showFrames = on;
    this.invalidate();
    if (this.lastState && this.solids) this.applyState(this.lastState);
  }

  // ---------------------------------------------------------------- external objects
  /** Spheres and capsules go into the solid batch, boxes into the box batch (no per-object mesh,
   *  so nothing to create or dispose when objects come and go). */
  updateObjects(list) {
    const seen = this.seenObjects || (this.seenObjects = new Set());
    seen.clear();
    const boxes = this.boxes, solids = this.solids, p = this.tmpV, q = this.tmpQ;
    boxes.begin();
    for (const o of list) {
      seen.add(o.name);
      const sh = o.shape || { type: 'sphere', radius: 0.05 };
      let e = this.objects.get(o.name);
      if (!e) this.objects.set(o.name, e = { shape: sh, stale: false });
      e.shape = sh;
      e.stale = !!o.stale;
      const col = o.stale ? STALE_COLOR : OBJECT_COLOR, alpha = o.stale ? 0.3 : 0.55;
      p.set(o.position[0], o.position[1], o.position[2]);
      if (o.orientation) q.set(o.orientation[0], o.orientation[1], o.orientation[2], o.orientation[3]); else q.identity();
      if (sh.type === 'box') {
        boxes.add(p, q, sh.size[0], sh.size[1], sh.size[2], 0, col.r, col.g, col.b, alpha);
      } else if (sh.type === 'capsule') {
        q.multiply(Y_TO_Z);
        solids.add(p, q, sh.radius, sh.radius, sh.radius, sh.radius > 0 ? sh.length / 2 / sh.radius : 0, col.r, col.g, col.b, alpha);
      } else {
        solids.add(p, q.identity(), sh.radius, sh.radius, sh.radius, 0, col.r, col.g, col.b, alpha);
      }
    }
    boxes.end();
    if (this.objects.size !== seen.size) {
      for (const name of [...this.objects.keys()]) if (!seen.has(name)) this.objects.delete(name);
    }
  }

  // ---------------------------------------------------------------- targets + gizmos
  /** Target handles keyed "task" or "task/point". Each has an anchor (an Object3D the
   *  TransformControls gizmo moves), drawn as a ball in the solid batch, the frame's current
   *  position (a smaller ball) and a dashed line between the two (in the line batch). */
  ensureTarget(key, task, point, kind) {
    let h = this.targets.get(key);
    if (h) return h;
    if (this.targets.size >= MAX_TARGET_HANDLES) return null;
    const anchor = new THREE.Object3D();
    anchor.name = key;
    this.scene.add(anchor);
    const gizmo = new TransformControls(this.camera, this.canvas);
    gizmo.setSize(0.55);
    gizmo.setSpace('world');
    gizmo.setMode(kind === 'orientation' ? 'rotate' : 'translate');
    gizmo.attach(anchor);
    const helper = gizmo.getHelper();
    this.scene.add(helper);
    const label = document.createElement('div');
    label.className = 'target-label';
    label.textContent = key;
    // Where targets stack, only one gizmo shows: clicking (tapping) another's label picks it.
    label.addEventListener('click', () => { this.focusKey = key; this.invalidate(); });
    this.container.appendChild(label);
    h = { key, task, point, kind, anchor, current: [0, 0, 0], hasCurrent: false, gizmo, helper, label, dragging: false, releasedAt: 0, enabled: true, labelX: NaN, labelY: NaN,
      sx: 0, sy: 0, onScreen: false, stacked: false };
    gizmo.addEventListener('dragging-changed', (e) => {
      h.dragging = e.value;
      this.orbit.enabled = !e.value;
      if (!e.value) h.releasedAt = performance.now();
      this.activeDrag = e.value ? h : null;
      this.dispatchEvent(new CustomEvent(e.value ? 'dragstart' : 'dragend', { detail: h }));
    });
    gizmo.addEventListener('change', () => this.invalidate()); // hover highlight, drag
    gizmo.addEventListener('objectChange', () => this.dispatchEvent(new CustomEvent('targetmove', { detail: h })));
    this.targets.set(key, h);
    this.setGizmoEnabled(this.gizmosEnabled ?? true);
    return h;
  }

  updateTargets(targets) {
    const seen = this.seenTargets || (this.seenTargets = new Set());
    seen.clear();
    for (const task in targets) {
      const t = targets[task];
      if (t.points) {
        for (const pt in t.points) {
          const v = t.points[pt];
          if (!v) continue;
          const h = this.ensureTarget(`${task}/${pt}`, task, pt, 'point');
          if (h) { this.placeTarget(h, v, null, null); seen.add(h.key); }
        }
        continue;
      }
      const kind = t.point ? 'gaze' : t.position ? (t.orientation ? 'pose' : 'position') : t.orientation ? 'orientation' : null;
      if (!kind) continue;
      let h = this.ensureTarget(task, task, null, kind);
      if (h && h.kind !== kind) { this.removeTarget(task); h = this.ensureTarget(task, task, null, kind); }
      if (!h) continue;
      seen.add(task);
      this.placeTarget(h, t.point || t.position || t.current, t.orientation || null, t.current || null);
    }
    if (seen.size !== this.targets.size) {
      for (const key of [...this.targets.keys()]) if (!seen.has(key)) this.removeTarget(key);
    }
  }

  /** A task (or one of its points) went away: its gizmo and label go too. */
  removeTarget(key) {
    const h = this.targets.get(key);
    if (!h) return;
    if (h.dragging) { this.orbit.enabled = true; this.activeDrag = null; }
    h.gizmo.detach();
    h.gizmo.dispose();
    this.canvas.style.touchAction = 'none'; // dispose() handed the shared canvas back to touch scrolling
    this.scene.remove(h.helper, h.anchor);
    h.label.remove();
    this.targets.delete(key);
    this.invalidate();
  }

  placeTarget(h, p, quat, current) {
    // While the user drags a handle (and shortly after) the gizmo leads: the state follows it.
    const holding = h.dragging || performance.now() - h.releasedAt < 400;
    if (!holding && p) {
      h.anchor.position.set(p[0], p[1], p[2]);
      if (quat) h.anchor.quaternion.set(quat[0], quat[1], quat[2], quat[3]);
    }
    if (current) {
      h.hasCurrent = true;
      h.current[0] = current[0]; h.current[1] = current[1]; h.current[2] = current[2];
    }
  }

  /** The targets' balls and dashed lines at their anchors' positions (which a drag moves between
   *  state frames): appended to what the state filled in the solid and line batches. */
  addTargets() {
    const solids = this.solids, lines = this.lineBatch;
    if (!solids) return;
    solids.n = this.solidBase;
    lines.n = this.lineBase;
    const q = this.tmpQ.identity(), v = this.tmpV, a = this.tmpA || (this.tmpA = [0, 0, 0]), b = this.tmpB || (this.tmpB = [0, 0, 0]);
    for (const h of this.targets.values()) {
      const t = h.anchor.position;
      const tc = this.locked ? LOCKED_COLOR : TARGET_COLOR;
      solids.add(t, q, TARGET_RADIUS, TARGET_RADIUS, TARGET_RADIUS, 0, tc.r, tc.g, tc.b, 0.95);
      if (!h.hasCurrent) continue;
      const c = h.current;
      const r = 0.6 * TARGET_RADIUS;
      solids.add(v.set(c[0], c[1], c[2]), q, r, r, r, 0, CURRENT_COLOR.r, CURRENT_COLOR.g, CURRENT_COLOR.b, 0.9);
      // dashes from the current position to the target
      const len = Math.hypot(t.x - c[0], t.y - c[1], t.z - c[2]);
      if (len < 1e-6) continue;
      const period = Math.max(DASH + GAP, len / MAX_DASHES), dash = period * DASH / (DASH + GAP);
      for (let s0 = 0; s0 < len; s0 += period) {
        const s1 = Math.min(len, s0 + dash);
        for (let k = 0; k < 3; k++) {
          const from = c[k], d = (k === 0 ? t.x : k === 1 ? t.y : t.z) - from;
          a[k] = from + d * s0 / len; b[k] = from + d * s1 / len;
        }
        lines.add(a, 0, b, 0, TARGET_COLOR.r, TARGET_COLOR.g, TARGET_COLOR.b, 0.8);
      }
    }
    solids.end();
    lines.end();
  }

  setGizmoEnabled(on) {
    this.gizmosEnabled = on;
    this.invalidate();
    for (const h of this.targets.values()) {
      h.gizmo.enabled = on && !this.locked && !h.stacked;
      h.helper.visible = on && !this.locked && !h.stacked;
      const text = this.locked ? `${h.key} — locked (e-stop)` : h.key;
      if (h.label.textContent !== text) {
        h.label.textContent = text;
        h.label.classList.toggle('locked', this.locked);
        h.labelW = 0; // measured again at the next render
        h.labelX = NaN;
      }
    }
  }

  setGizmoMode(mode) {
    this.gizmoMode = mode;
    this.invalidate();
    for (const h of this.targets.values()) {
      if (h.kind === 'pose') h.gizmo.setMode(mode);
    }
  }

  /** Screen position (CSS px, relative to the canvas) of a target handle, for tests and tooltips. */
  screenOf(obj) {
    const v = obj.getWorldPosition ? obj.getWorldPosition(this.tmpV) : this.tmpV.set(obj.x, obj.y, obj.z);
    v.project(this.camera);
    const r = this.canvas.getBoundingClientRect();
    return { x: r.left + (v.x + 1) / 2 * r.width, y: r.top + (1 - v.y) / 2 * r.height, visible: v.z < 1 };
  }

  // ---------------------------------------------------------------- skeleton overlay
  buildSkeleton() {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(MAX_SKELETON_BONES * 6), 3).setUsage(THREE.DynamicDrawUsage));
    g.setDrawRange(0, 0);
    this.skeletonLines = new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: 0x7fdbca, depthTest: false, transparent: true }));
    this.skeletonLines.frustumCulled = false;
    this.skeletonLines.renderOrder = 6;
    const pg = new THREE.BufferGeometry();
    pg.setAttribute('position', new THREE.BufferAttribute(new Float32Array(MAX_SKELETON_JOINTS * 3), 3).setUsage(THREE.DynamicDrawUsage));
    pg.setDrawRange(0, 0);
    this.skeletonPoints = new THREE.Points(pg, new THREE.PointsMaterial({ color: 0x7fdbca, size: 7, sizeAttenuation: false, depthTest: false }));
    this.skeletonPoints.frustumCulled = false;
    this.skeletonPoints.renderOrder = 6;
    // hidden while empty (an empty draw call still costs its state changes)
    this.skeletonLines.visible = this.skeletonPoints.visible = false;
    this.scene.add(this.skeletonLines, this.skeletonPoints);
    this.skeletonActive = false;
  }

  /** skeleton: {joints: {name: [x,y,z]}, bones: [[nameA, nameB], ...]} in the world frame, or null. */
  updateSkeleton(sk) {
    this.invalidate();
    if (!sk || !sk.joints) {
      if (this.skeletonActive) {
        this.skeletonLines.geometry.setDrawRange(0, 0);
        this.skeletonPoints.geometry.setDrawRange(0, 0);
        this.skeletonLines.visible = this.skeletonPoints.visible = false;
        this.skeletonActive = false;
      }
      return;
    }
    this.skeletonActive = true;
    const pa = this.skeletonPoints.geometry.attributes.position.array;
    let n = 0;
    for (const name in sk.joints) {
      if (n >= MAX_SKELETON_JOINTS) break;
      const p = sk.joints[name];
      if (!p) continue;
      pa[n * 3] = p[0]; pa[n * 3 + 1] = p[1]; pa[n * 3 + 2] = p[2];
      n++;
    }
    this.skeletonPoints.geometry.setDrawRange(0, n);
    this.skeletonPoints.visible = n > 0;
    markRange(this.skeletonPoints.geometry.attributes.position, n * 3);
    const la = this.skeletonLines.geometry.attributes.position.array;
    let b = 0;
    for (const [x, y] of sk.bones || []) {
      if (b >= MAX_SKELETON_BONES) break;
      const p = sk.joints[x], q = sk.joints[y];
      if (!p || !q) continue;
      la.set(p, b * 6);
      la.set(q, b * 6 + 3);
      b++;
    }
    this.skeletonLines.geometry.setDrawRange(0, 2 * b);
    this.skeletonLines.visible = b > 0;
    markRange(this.skeletonLines.geometry.attributes.position, b * 6);
  }

  // ---------------------------------------------------------------- hover: distance of a pair
  onPointerMove(e) {
    this.invalidate();
    if (!this.model || this.activeDrag) return;
    const r = this.canvas.getBoundingClientRect();
    const mx = e.clientX - r.left, my = e.clientY - r.top;
    const pos = this.pairLines.geometry.attributes.position.array;
    let best = -1, bestD = 64; // px²
    const a = this.tmpV, b = this.tmpV2;
    for (let k = 0; k < this.pairCount; k++) {
      a.set(pos[k * 6], pos[k * 6 + 1], pos[k * 6 + 2]).project(this.camera);
      b.set(pos[k * 6 + 3], pos[k * 6 + 4], pos[k * 6 + 5]).project(this.camera);
      if (a.z > 1 || b.z > 1) continue;
      const ax = (a.x + 1) / 2 * r.width, ay = (1 - a.y) / 2 * r.height;
      const bx = (b.x + 1) / 2 * r.width, by = (1 - b.y) / 2 * r.height;
      const d2 = segDist2(mx, my, ax, ay, bx, by);
      if (d2 < bestD) { bestD = d2; best = k; }
    }
    if (best < 0) {
      this.tooltip.hidden = true;
      this.hoverPair = -1;
      return;
    }
    const i = this.pairSlot[best];
    this.hoverPair = i;
    const mp = this.pairIndex.get(i);
    const sp = this.lastState?.pairs?.find((p) => p.i === i);
    if (!mp || !sp) return;
    this.tooltip.hidden = false;
    this.tooltip.style.left = `${mx + 14}px`;
    this.tooltip.style.top = `${my + 10}px`;
    const band = sp.d <= mp.d_s ? 'inside d_s' : sp.d < mp.d_i ? 'within d_i — constraint acts' : 'beyond d_i — inactive';
    this.tooltip.innerHTML = `<b>${escapeHtml(pairLabel(mp, this.lastState?.objects))}</b><br>d = ${cm(sp.d)} <span class="dim">(${band})</span><br>` +
      `<span class="dim">d_s ${cm(mp.d_s)} · d_i ${cm(mp.d_i)} · ε ${mp.epsilon} m/s</span>` +
      (sp.active ? '<br><span class="warn">constraint active in the solution</span>' : '');
    this.dispatchEvent(new CustomEvent('hoverpair', { detail: i }));
  }

  /** Something visible changed: the next animation frame renders. */
  invalidate() { this.needsRender = true; }

  /** Called every animation frame: advances the orbit damping and tells whether to render. */
  wantsRender() {
    this.orbit.update(); // dispatches 'change' (→ invalidate) while the camera moves
    return this.needsRender || this.continuous;
  }

  render() {
    this.needsRender = false;
    this.renders++;
    this.addTargets();
    if (this.witness) this.witness.material.uniforms.pointSize.value = 6 * this.pixelRatio;
    this.renderer.render(this.scene, this.camera);
    this.placeLabels();
  }

  /** Target names next to their handles and (option) the nearest pairs' distances at their lines:
   *  DOM labels moved with a transform, kept inside the view, off its toolbar and legend, and
   *  apart from each other (a label that would overlap moves down, or up, or is hidden). The view's
   *  size is the one resize() saw (reading clientWidth here could force a layout every frame), and
   *  a label is only restyled when it moved (else the page's style and layers are redone per frame). */
  placeLabels() {
    const w = this.width, hgt = this.height;
    const placed = this.placed;
    placed.length = 0;
    for (const c of this.chrome || []) placed.push(c);
    const obstacles = placed.length;
    for (const h of this.targets.values()) {
      const v = h.anchor.getWorldPosition(this.tmpV).project(this.camera);
      const show = this.gizmosEnabled !== false && v.z < 1;
      if (!show) { if (!h.label.hidden) h.label.hidden = true; continue; }
      if (h.label.hidden) h.label.hidden = false;
      if (!h.labelW) { h.labelW = h.label.offsetWidth; h.labelH = h.label.offsetHeight; }
      h.sx = (v.x + 1) / 2 * w; h.sy = (1 - v.y) / 2 * hgt;
      const y = this.fitLabel(placed, obstacles, h.sx + 12, h.sy - 26, h.labelW, h.labelH, w, hgt);
      if (y === null) { h.label.hidden = true; continue; }
      const x = this.fitX;
      if (x === h.labelX && y === h.labelY) continue;
      h.labelX = x; h.labelY = y;
      h.label.style.transform = `translate(${x}px, ${y}px)`;
    }
    if (this.targets.size > 1 && !this.activeDrag) this.updateStacking();
    const attr = this.pairLines ? this.pairLines.geometry.attributes : null;
    for (let j = 0; j < this.distLabels.length; j++) {
      const L = this.distLabels[j], slot = this.nearest[j];
      let show = this.showDistances && attr && slot >= 0 && slot < this.pairCount;
      let sx = 0, sy = 0;
      if (show) {
        const a = attr.position.array, o = slot * 6;
        const v = this.tmpV.set((a[o] + a[o + 3]) / 2, (a[o + 1] + a[o + 4]) / 2, (a[o + 2] + a[o + 5]) / 2).project(this.camera);
        show = v.z < 1;
        sx = (v.x + 1) / 2 * w + 6; sy = (1 - v.y) / 2 * hgt - 8;
      }
      if (show) {
        const text = cm(this.nearestD[j]);
        if (text !== L.text) {
          L.text = text;
          L.el.textContent = text;
          const c = attr.color.array, k = slot * 8;
          L.el.style.borderLeftColor = `rgb(${(c[k] * 255) | 0},${(c[k + 1] * 255) | 0},${(c[k + 2] * 255) | 0})`;
        }
        if (L.el.hidden) { L.el.hidden = false; L.w = 0; }
        if (!L.w) { L.w = Math.max(L.el.offsetWidth, 60); L.h = L.el.offsetHeight; }
        const y = this.fitLabel(placed, obstacles, sx, sy, L.w, L.h, w, hgt);
        show = y !== null;
        if (show && (this.fitX !== L.x || y !== L.y)) {
          L.x = this.fitX; L.y = y;
          L.el.style.transform = `translate(${L.x}px, ${y}px)`;
        }
      }
      if (!show && !L.el.hidden) L.el.hidden = true;
    }
  }

  /** Targets at (nearly) one place on screen would stack their gizmos, and a drag would pick one
   *  by chance: there only the focused target's gizmo shows (else the first one's); the others'
   *  labels say so and a click on one makes it the focused target. */
  updateStacking() {
    const shown = this.shownGizmos;
    shown.length = 0;
    const focus = this.focusKey != null ? this.targets.get(this.focusKey) : null;
    let changed = false;
    for (let pass = 0; pass < 2; pass++) {
      for (const h of this.targets.values()) {
        if ((pass === 0) !== (h === focus)) continue;
        let stacked = false;
        for (let i = 0; i < shown.length && !stacked; i++) stacked = Math.hypot(shown[i].sx - h.sx, shown[i].sy - h.sy) < STACKED_PX;
        if (!stacked) shown.push(h);
        if (stacked !== h.stacked) {
          h.stacked = stacked;
          h.label.classList.toggle('stacked', stacked);
          h.labelW = 0; // its border changed: measured again
          h.label.title = stacked ? 'Another target is at the same place: click to show this one\u2019s gizmo' : '';
          changed = true;
        }
      }
    }
    if (changed) this.setGizmoEnabled(this.gizmosEnabled ?? true);
  }

  /** A place for a w×h label wanted at (x, y): inside the view and clear of every rectangle in
   *  placed; returns its y (its x in this.fitX) and adds it to placed, or null when none is free. */
  fitLabel(placed, obstacles, x, y, w, h, W, H) {
    x = Math.round(Math.min(Math.max(x, 2), W - w - 2));
    y = Math.round(Math.min(Math.max(y, 2), H - h - 2));
    let best = null;
    for (let dir = 1; dir >= -1; dir -= 2) {
      let yy = y;
      for (let tries = 0; tries < 12 && yy >= 2 && yy + h <= H - 2; tries++) {
        let hit = null;
        for (let i = 0; i < placed.length && !hit; i++) {
          const p = placed[i];
          if (x < p.x + p.w + LABEL_GAP && x + w + LABEL_GAP > p.x && yy < p.y + p.h + LABEL_GAP && yy + h + LABEL_GAP > p.y) hit = p;
        }
        if (!hit) { best = yy; break; }
        yy = dir > 0 ? Math.ceil(hit.y + hit.h + LABEL_GAP) : Math.floor(hit.y - h - LABEL_GAP);
      }
      if (best !== null) break;
    }
    if (best === null) return null;
    this.fitX = x;
    const r = placed.length - obstacles < this.labelPool?.length ? this.labelPool[placed.length - obstacles] : null;
    const rect = r || {};
    if (!r) (this.labelPool || (this.labelPool = [])).push(rect);
    rect.x = x; rect.y = best; rect.w = w; rect.h = h;
    placed.push(rect);
    return best;
  }

  /** Renders a frame and reads it back (same task, so no preserveDrawingBuffer needed): the number
   *  of distinct colours (5 bits per channel) and of pixels that differ from the background. */
  canvasStats() {
    this.render();
    const gl = this.renderer.getContext();
    const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const colours = new Set();
    let nonBg = 0;
    for (let i = 0; i < px.length; i += 4) {
      colours.add(((px[i] >> 3) << 10) | ((px[i + 1] >> 3) << 5) | (px[i + 2] >> 3));
      if (Math.abs(px[i] - 15) + Math.abs(px[i + 1] - 20) + Math.abs(px[i + 2] - 27) > 30) nonBg++;
    }
    return { width: w, height: h, colours: colours.size, nonBg, total: w * h };
  }

  capsuleCount() {
    return this.solids ? this.drawnCapsules : 0;
  }

  /** Linear RGB tint of capsule i as drawn (its instance colour). */
  capsuleColor(i) {
    return this.solids.colorAt(i).slice(0, 3);
  }
}

function isSoftwareGl() {
  try {
    const gl = document.createElement('canvas').getContext('webgl2');
    if (!gl) return false;
    const ext = gl.getExtension('WEBGL_debug_renderer_info');
    const name = String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
    gl.getExtension('WEBGL_lose_context')?.loseContext();
    return /swiftshader|llvmpipe|softpipe|software/i.test(name);
  } catch {
    return false;
  }
}

function sameShape(a, b) {
  return a.type === b.type && a.radius === b.radius && a.length === b.length &&
    (!a.size || !b.size ? a.size === b.size : a.size[0] === b.size[0] && a.size[1] === b.size[1] && a.size[2] === b.size[2]);
}

function markRange(attr, count) {
  attr.clearUpdateRanges();
  attr.addUpdateRange(0, Math.max(count, 0));
  attr.needsUpdate = true;
}

function segDist2(px, py, ax, ay, bx, by) {
  const dx = bx - ax, dy = by - ay;
  const l2 = dx * dx + dy * dy;
  let t = l2 > 0 ? ((px - ax) * dx + (py - ay) * dy) / l2 : 0;
  t = Math.max(0, Math.min(1, t));
  const x = ax + t * dx - px, y = ay + t * dy - py;
  return x * x + y * y;
}

export function escapeHtml(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' })[c]);
}
