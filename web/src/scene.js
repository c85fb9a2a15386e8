// The 3-D view: capsules (instanced, transparent, tinted by their closest distance), closest-point
// lines of every evaluated pair (a fixed pool of line segments updated in place), external objects,
// targets with TransformControls gizmos, link frames, a skeleton overlay. World frame is z-up.
//
// Nothing here allocates per frame: every buffer is sized from the model once (setModel) and then
// updated in place; geometries and materials are shared and disposed when the model changes.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { TransformControls } from 'three/addons/controls/TransformControls.js';
import { distanceColor, NEUTRAL } from './colors.js';

const Y = new THREE.Vector3(0, 1, 0);
const MAX_SKELETON_JOINTS = 64;
const MAX_SKELETON_BONES = 64;
const MAX_TARGET_HANDLES = 16;

export class SceneView extends EventTarget {
  /** opts: pixelRatio (fixed; no dynamic resolution), antialias, continuous (render every
   *  animation frame, not only when something changed) — see viewOptions in main.js. */
  constructor(container, opts = {}) {
    super();
    this.container = container;
    // Software rasterisers (SwiftShader, llvmpipe: no GPU, headless) pay dearly for MSAA.
    this.softwareGl = isSoftwareGl();
    this.renderer = new THREE.WebGLRenderer({ antialias: opts.antialias ?? !this.softwareGl, powerPreference: 'high-performance' });
    this.fixedPixelRatio = opts.pixelRatio || null;
    this.maxPixelRatio = this.fixedPixelRatio || Math.min(window.devicePixelRatio || 1, this.softwareGl ? 1 : 2);
    this.pixelRatio = this.maxPixelRatio;
    // Dynamic resolution goes down to this (a software rasteriser pays per pixel).
    this.minPixelRatio = this.softwareGl ? 0.5 : 0.75;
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

    this.scene.add(new THREE.HemisphereLight(0xdde8ff, 0x202830, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.8);
    sun.position.set(2, -3, 5);
    this.scene.add(sun);

    // Floor: a grid in the xy plane plus world axes at the origin.
    const grid = new THREE.GridHelper(6, 30, 0x3a4a5c, 0x223040);
    grid.rotation.x = Math.PI / 2;
    grid.material.transparent = true;
    grid.material.opacity = 0.8;
    this.scene.add(grid);
    const worldAxes = new THREE.AxesHelper(0.25);
    worldAxes.material.depthTest = false;
    worldAxes.renderOrder = 2;
    this.scene.add(worldAxes);
    this.staticDisposables = [grid.geometry, grid.material, worldAxes.geometry, worldAxes.material];

    // Shared geometries and materials. Without a GPU (SwiftShader) a frame's cost is mostly the
    // rasteriser's: per vertex and per covered pixel. Hence 16-sided capsules (smooth normals hide
    // the facets at these sizes; 144 triangles per half-sphere instead of 480) and Lambert shading
    // (translucent shapes need no PBR): together about a third less GPU time per frame
    // (docs/dashboard.md, Performance).
    this.cylGeom = new THREE.CylinderGeometry(1, 1, 1, 16, 1, true);
    this.capGeom = new THREE.SphereGeometry(1, 16, 5, 0, Math.PI * 2, 0, Math.PI / 2);
    this.capsuleMat = new THREE.MeshLambertMaterial({ color: 0xffffff, transparent: true, opacity: 0.42, depthWrite: false });
    this.unitSphere = new THREE.SphereGeometry(1, 16, 10);
    this.unitBox = new THREE.BoxGeometry(1, 1, 1);
    this.objectMat = new THREE.MeshLambertMaterial({ color: 0xb58cff, transparent: true, opacity: 0.55, depthWrite: false });
    this.staleMat = new THREE.MeshLambertMaterial({ color: 0x777777, transparent: true, opacity: 0.3, depthWrite: false });
    this.targetMat = new THREE.MeshBasicMaterial({ color: 0xffd166, depthTest: false, transparent: true, opacity: 0.95 });
    this.currentMat = new THREE.MeshBasicMaterial({ color: 0x5eb1ff, depthTest: false, transparent: true, opacity: 0.9 });
    this.targetMarkerGeom = new THREE.SphereGeometry(0.018, 16, 10);

    this.model = null;
    this.capsuleMeshes = null;
    this.pairLines = null;
    this.witness = null;
    this.axisLines = null;
    this.frames = null;
    this.objects = new Map(); // name -> {mesh, shapeKey, ownGeom}
    this.targets = new Map(); // key -> handle (see ensureTarget)
    this.activeDrag = null;
    this.showFrames = false;
    this.showFarPairs = true;
    this.gizmoMode = 'translate';
    this.pairCount = 0;
    this.lastState = null;
    this.hoverPair = -1;
    this.capsuleMin = new Float32Array(0);

    this.tooltip = document.createElement('div');
    this.tooltip.className = 'tooltip';
    this.tooltip.hidden = true;
    container.appendChild(this.tooltip);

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

  resetCamera() {
    this.camera.position.set(1.6, -1.15, 1.5);
    this.orbit.target.set(0.15, 0, 1.0);
    this.orbit.update();
    this.invalidate();
  }

  /** Dynamic resolution: called once a second with the measured frame rate (renders per second),
   *  per-frame work, and whether every animation frame had something to render. */
  adaptResolution(fps, workMs, busy = true) {
    if (this.fixedPixelRatio) return;
    let pr = this.pixelRatio;
    this.slowChecks = fps < 30 && busy ? (this.slowChecks || 0) + 1 : 0;
    if (this.slowChecks >= 2 && pr > this.minPixelRatio) { pr = Math.max(this.minPixelRatio, pr - 0.25); this.slowChecks = 0; }
    else if ((fps > 50 || !busy) && workMs < 6 && pr < this.maxPixelRatio) pr = Math.min(this.maxPixelRatio, pr + 0.25);
    if (pr !== this.pixelRatio) {
      this.pixelRatio = pr;
      this.renderer.setPixelRatio(pr);
      this.resize();
    }
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth), h = Math.max(1, this.container.clientHeight);
    this.width = w;
    this.height = h;
    this.renderer.setSize(w, h, false);
    this.canvas.style.width = w + 'px';
    this.canvas.style.height = h + 'px';
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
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
    if (samePools) return; // only parameters changed: the pools stay
    this.disposeModelObjects();
    const n = model.capsules.length;
    this.capsuleMin = new Float32Array(n);

    const cyl = new THREE.InstancedMesh(this.cylGeom, this.capsuleMat, n);
    const caps = new THREE.InstancedMesh(this.capGeom, this.capsuleMat, 2 * n);
    cyl.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    caps.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    for (let i = 0; i < n; i++) {
      cyl.setColorAt(i, this.tmpC.setRGB(...NEUTRAL));
      caps.setColorAt(2 * i, this.tmpC);
      caps.setColorAt(2 * i + 1, this.tmpC);
    }
    cyl.frustumCulled = false;
    caps.frustumCulled = false;
    cyl.renderOrder = 1;
    caps.renderOrder = 1;
    cyl.count = 0;
    caps.count = 0;
    this.scene.add(cyl, caps);
    this.capsuleMeshes = { cyl, caps };

    // Capsule centre segments (thin lines, help read the skeleton of capsules).
    const axisGeom = new THREE.BufferGeometry();
    axisGeom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(n * 6), 3).setUsage(THREE.DynamicDrawUsage));
    const axisLines = new THREE.LineSegments(axisGeom, new THREE.LineBasicMaterial({ color: 0x8fb3d9, transparent: true, opacity: 0.35 }));
    axisLines.frustumCulled = false;
    axisGeom.setDrawRange(0, 0);
    this.scene.add(axisLines);
    this.axisLines = axisLines;

    // Closest-point lines: one segment per model pair (the pool), drawn for the evaluated ones.
    const m = model.pairs.length;
    const lg = new THREE.BufferGeometry();
    lg.setAttribute('position', new THREE.BufferAttribute(new Float32Array(m * 6), 3).setUsage(THREE.DynamicDrawUsage));
    lg.setAttribute('color', new THREE.BufferAttribute(new Float32Array(m * 8), 4).setUsage(THREE.DynamicDrawUsage));
    lg.setDrawRange(0, 0);
    const lines = new THREE.LineSegments(lg, new THREE.LineBasicMaterial({ vertexColors: true, transparent: true, depthTest: false }));
    lines.frustumCulled = false;
    lines.renderOrder = 3;
    this.scene.add(lines);
    this.pairLines = lines;
    this.pairSlot = new Int32Array(m); // draw slot -> pair index (for hover)

    const wg = new THREE.BufferGeometry();
    wg.setAttribute('position', new THREE.BufferAttribute(new Float32Array(m * 6), 3).setUsage(THREE.DynamicDrawUsage));
    wg.setAttribute('color', new THREE.BufferAttribute(new Float32Array(m * 8), 4).setUsage(THREE.DynamicDrawUsage));
    wg.setDrawRange(0, 0);
    const pts = new THREE.Points(wg, new THREE.PointsMaterial({ size: 5, sizeAttenuation: false, vertexColors: true, transparent: true, depthTest: false }));
    pts.frustumCulled = false;
    pts.renderOrder = 3;
    this.scene.add(pts);
    this.witness = pts;

    // Link frames: one small axes triad per link (state frames' "links" poses), drawn on demand.
    const frameCount = model.links.length;
    const fg = new THREE.BufferGeometry();
    fg.setAttribute('position', new THREE.BufferAttribute(new Float32Array(frameCount * 18), 3).setUsage(THREE.DynamicDrawUsage));
    const fc = new Float32Array(frameCount * 18);
    for (let i = 0; i < frameCount; i++) {
      fc.set([1, 0.3, 0.3, 1, 0.3, 0.3, 0.3, 1, 0.4, 0.3, 1, 0.4, 0.35, 0.55, 1, 0.35, 0.55, 1], i * 18);
    }
    fg.setAttribute('color', new THREE.BufferAttribute(fc, 3));
    fg.setDrawRange(0, 0);
    const frames = new THREE.LineSegments(fg, new THREE.LineBasicMaterial({ vertexColors: true, depthTest: false, transparent: true }));
    frames.frustumCulled = false;
    frames.renderOrder = 4;
    frames.visible = this.showFrames;
    this.scene.add(frames);
    this.frames = frames;
  }

  disposeModelObjects() {
    for (const o of [this.capsuleMeshes?.cyl, this.capsuleMeshes?.caps]) {
      if (o) { this.scene.remove(o); o.dispose(); }
    }
    for (const o of [this.axisLines, this.pairLines, this.witness, this.frames]) {
      if (o) { this.scene.remove(o); o.geometry.dispose(); o.material.dispose(); }
    }
    this.capsuleMeshes = this.axisLines = this.pairLines = this.witness = this.frames = null;
  }

  // ---------------------------------------------------------------- state (per received frame)
  applyState(s) {
    this.lastState = s;
    this.invalidate();
    if (!this.model || !this.capsuleMeshes) return;
    const caps = s.capsules || [];
    const n = Math.min(caps.length, this.model.capsules.length);
    const min = this.capsuleMin;
    const minBand = this.capsuleBand || (this.capsuleBand = new Float32Array(min.length));
    min.fill(Infinity);

    // Pair lines + per-capsule closest distance (relative to the pair's d_s/d_i).
    const pairs = s.pairs || [];
    const pos = this.pairLines.geometry.attributes.position.array;
    const col = this.pairLines.geometry.attributes.color.array;
    const wpos = this.witness.geometry.attributes.position.array;
    const wcol = this.witness.geometry.attributes.color.array;
    const rgb = this.rgb;
    let k = 0;
    const capacity = this.pairSlot.length;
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
      const alpha = band === 0 ? 1 : band === 1 ? 0.95 : 0.22;
      const o = k * 6;
      pos[o] = p.a[0]; pos[o + 1] = p.a[1]; pos[o + 2] = p.a[2];
      pos[o + 3] = p.b[0]; pos[o + 4] = p.b[1]; pos[o + 5] = p.b[2];
      wpos[o] = p.a[0]; wpos[o + 1] = p.a[1]; wpos[o + 2] = p.a[2];
      wpos[o + 3] = p.b[0]; wpos[o + 4] = p.b[1]; wpos[o + 5] = p.b[2];
      const c = k * 8;
      for (let v = 0; v < 2; v++) {
        col[c + 4 * v] = rgb[0]; col[c + 4 * v + 1] = rgb[1]; col[c + 4 * v + 2] = rgb[2]; col[c + 4 * v + 3] = alpha;
        wcol[c + 4 * v] = rgb[0]; wcol[c + 4 * v + 1] = rgb[1]; wcol[c + 4 * v + 2] = rgb[2];
        wcol[c + 4 * v + 3] = band === 2 ? 0.0 : 1;
      }
      this.pairSlot[k] = p.i;
      k++;
    }
    this.pairCount = k;
    const lg = this.pairLines.geometry, wg = this.witness.geometry;
    lg.setDrawRange(0, 2 * k);
    wg.setDrawRange(0, 2 * k);
    markRange(lg.attributes.position, k * 6);
    markRange(lg.attributes.color, k * 8);
    markRange(wg.attributes.position, k * 6);
    markRange(wg.attributes.color, k * 8);

    // Capsules.
    const { cyl, caps: capMesh } = this.capsuleMeshes;
    const m = this.tmpM, q = this.tmpQ, a = this.tmpV, b = this.tmpV2, sc = this.tmpS, color = this.tmpC;
    const axis = this.axisLines.geometry.attributes.position.array;
    for (let i = 0; i < n; i++) {
      const c = caps[i];
      a.set(c[0], c[1], c[2]);
      b.set(c[3], c[4], c[5]);
      const r = c[6];
      b.sub(a);
      const len = b.length();
      if (len > 1e-9) b.multiplyScalar(1 / len); else b.set(0, 0, 1);
      q.setFromUnitVectors(Y, b);
      // cylinder centred between a and b
      sc.set(r, Math.max(len, 1e-6), r);
      m.compose(this.tmpV.set(c[0] + c[3], c[1] + c[4], c[2] + c[5]).multiplyScalar(0.5), q, sc);
      cyl.setMatrixAt(i, m);
      sc.set(r, r, r);
      m.compose(this.tmpV.set(c[3], c[4], c[5]), q, sc);
      capMesh.setMatrixAt(2 * i + 1, m);
      q.setFromUnitVectors(Y, b.negate());
      m.compose(this.tmpV.set(c[0], c[1], c[2]), q, sc);
      capMesh.setMatrixAt(2 * i, m);
      for (let t = 0; t < 6; t++) axis[i * 6 + t] = c[t];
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
      cyl.setColorAt(i, color);
      capMesh.setColorAt(2 * i, color);
      capMesh.setColorAt(2 * i + 1, color);
    }
    cyl.count = n;
    capMesh.count = 2 * n;
    cyl.instanceMatrix.needsUpdate = true;
    capMesh.instanceMatrix.needsUpdate = true;
    cyl.instanceColor.needsUpdate = true;
    capMesh.instanceColor.needsUpdate = true;
    this.axisLines.geometry.setDrawRange(0, 2 * n);
    this.axisLines.geometry.attributes.position.needsUpdate = true;

    if (this.frames.visible) this.updateFrames(s);
    this.updateObjects(s.objects || []);
    this.updateTargets(s.targets || {});
    this.updateSkeleton(s.skeleton || null);
  }

  /** One RGB triad (x, y, z axes, 8 cm) per link pose of the state frame. */
  updateFrames(s) {
    const arr = this.frames.geometry.attributes.position.array;
    const poses = s.links || [];
    const count = Math.min(poses.length, arr.length / 18);
    const L = 0.08, v = this.tmpV, q = this.tmpQ;
    for (let i = 0; i < count; i++) {
      const p = poses[i], o = i * 18;
      q.set(p[3], p[4], p[5], p[6]);
      for (let ax = 0; ax < 3; ax++) {
        v.set(ax === 0 ? L : 0, ax === 1 ? L : 0, ax === 2 ? L : 0).applyQuaternion(q);
        const k = o + ax * 6;
        arr[k] = p[0]; arr[k + 1] = p[1]; arr[k + 2] = p[2];
        arr[k + 3] = p[0] + v.x; arr[k + 4] = p[1] + v.y; arr[k + 5] = p[2] + v.z;
      }
    }
    this.frameCount = count;
    this.frames.geometry.setDrawRange(0, count * 6);
    markRange(this.frames.geometry.attributes.position, count * 18);
  }

  setShowFrames(on) {
    this.showFrames = on;
    this.invalidate();
    if (this.frames) this.frames.visible = on;
    if (on && this.lastState && this.frames) this.updateFrames(this.lastState);
  }

  // ---------------------------------------------------------------- external objects
  updateObjects(list) {
    const seen = this.seenObjects || (this.seenObjects = new Set());
    seen.clear();
    for (const o of list) {
      seen.add(o.name);
      const sh = o.shape || { type: 'sphere', radius: 0.05 };
      let e = this.objects.get(o.name);
      if (!e || !sameShape(e.shape, sh)) {
        if (e) this.removeObject(o.name);
        let geom = this.unitSphere, own = false;
        const mesh = new THREE.Mesh(geom, this.objectMat);
        if (sh.type === 'sphere') mesh.scale.setScalar(sh.radius);
        else if (sh.type === 'box') mesh.geometry = this.unitBox, mesh.scale.set(sh.size[0], sh.size[1], sh.size[2]);
        else if (sh.type === 'capsule') {
          geom = new THREE.CapsuleGeometry(sh.radius, sh.length, 5, 16);
          geom.rotateX(Math.PI / 2); // three's capsule is along y; ours along z
          mesh.geometry = geom;
          own = true;
        }
        mesh.renderOrder = 1;
        this.scene.add(mesh);
        e = { mesh, shape: { type: sh.type, radius: sh.radius, length: sh.length, size: sh.size && [...sh.size] }, ownGeom: own };
        this.objects.set(o.name, e);
      }
      e.mesh.position.set(o.position[0], o.position[1], o.position[2]);
      if (o.orientation) e.mesh.quaternion.set(o.orientation[0], o.orientation[1], o.orientation[2], o.orientation[3]);
      e.mesh.material = o.stale ? this.staleMat : this.objectMat;
    }
    if (this.objects.size !== seen.size) {
      for (const name of [...this.objects.keys()]) if (!seen.has(name)) this.removeObject(name);
    }
  }

  removeObject(name) {
    const e = this.objects.get(name);
    if (!e) return;
    this.scene.remove(e.mesh);
    this.invalidate();
    if (e.ownGeom) e.mesh.geometry.dispose();
    this.objects.delete(name);
  }

  // ---------------------------------------------------------------- targets + gizmos
  /** Target handles keyed "task" or "task/point". Each has a marker, a TransformControls gizmo and
   *  a line from the frame's current position to the target. */
  ensureTarget(key, task, point, kind) {
    let h = this.targets.get(key);
    if (h) return h;
    if (this.targets.size >= MAX_TARGET_HANDLES) return null;
    const anchor = new THREE.Object3D();
    anchor.name = key;
    const marker = new THREE.Mesh(this.targetMarkerGeom, this.targetMat);
    marker.renderOrder = 5;
    anchor.add(marker);
    this.scene.add(anchor);
    const current = new THREE.Mesh(this.targetMarkerGeom, this.currentMat);
    current.scale.setScalar(0.6);
    current.renderOrder = 5;
    current.visible = false;
    this.scene.add(current);
    const lg = new THREE.BufferGeometry();
    lg.setAttribute('position', new THREE.BufferAttribute(new Float32Array(6), 3).setUsage(THREE.DynamicDrawUsage));
    lg.setAttribute('lineDistance', new THREE.BufferAttribute(new Float32Array(2), 1).setUsage(THREE.DynamicDrawUsage));
    const link = new THREE.Line(lg, new THREE.LineDashedMaterial({ color: 0xffd166, dashSize: 0.02, gapSize: 0.015, depthTest: false, transparent: true, opacity: 0.8 }));
    link.frustumCulled = false;
    link.visible = false;
    link.renderOrder = 5;
    this.scene.add(link);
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
    this.container.appendChild(label);
    h = { key, task, point, kind, anchor, marker, current, link, gizmo, helper, label, dragging: false, releasedAt: 0, enabled: true, labelX: NaN, labelY: NaN };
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

  /** A task (or one of its points) went away: its gizmo, marker and line go too. */
  removeTarget(key) {
    const h = this.targets.get(key);
    if (!h) return;
    if (h.dragging) { this.orbit.enabled = true; this.activeDrag = null; }
    h.gizmo.detach();
    h.gizmo.dispose();
    this.scene.remove(h.helper, h.anchor, h.current, h.link);
    h.link.geometry.dispose();
    h.link.material.dispose();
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
      h.current.visible = true;
      h.current.position.set(current[0], current[1], current[2]);
      const arr = h.link.geometry.attributes.position.array;
      arr[0] = current[0]; arr[1] = current[1]; arr[2] = current[2];
      arr[3] = h.anchor.position.x; arr[4] = h.anchor.position.y; arr[5] = h.anchor.position.z;
      h.link.geometry.attributes.position.needsUpdate = true;
      // (Line.computeLineDistances would set a new attribute, i.e. a new GPU buffer, every frame.)
      const dist = h.link.geometry.attributes.lineDistance;
      dist.array[1] = Math.hypot(arr[3] - arr[0], arr[4] - arr[1], arr[5] - arr[2]);
      dist.needsUpdate = true;
      h.link.visible = true;
    }
  }

  setGizmoEnabled(on) {
    this.gizmosEnabled = on;
    this.invalidate();
    for (const h of this.targets.values()) {
      h.gizmo.enabled = on;
      h.helper.visible = on;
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
    this.tooltip.innerHTML = `<b>${escapeHtml(mp.name)}</b><br>d = ${(sp.d * 100).toFixed(1)} cm <span class="dim">(${band})</span><br>` +
      `<span class="dim">d_s ${(mp.d_s * 100).toFixed(1)} cm · d_i ${(mp.d_i * 100).toFixed(1)} cm · ε ${mp.epsilon}</span>` +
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
    this.renderer.render(this.scene, this.camera);
    // Target names next to their handles (DOM labels, moved with a transform). The view's size
    // is the one resize() saw (reading clientWidth here could force a layout every frame), and a
    // label is only restyled when it moved (else the page's style and layers are redone per frame).
    const w = this.width, hgt = this.height;
    for (const h of this.targets.values()) {
      const v = h.anchor.getWorldPosition(this.tmpV).project(this.camera);
      const show = this.gizmosEnabled !== false && v.z < 1;
      if (h.label.hidden === show) h.label.hidden = !show;
      if (!show) continue;
      const x = Math.round(((v.x + 1) / 2 * w + 12) * 10) / 10, y = Math.round(((1 - v.y) / 2 * hgt - 26) * 10) / 10;
      if (x === h.labelX && y === h.labelY) continue;
      h.labelX = x; h.labelY = y;
      h.label.style.transform = `translate(${x}px, ${y}px)`;
    }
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
    return this.capsuleMeshes ? this.capsuleMeshes.cyl.count : 0;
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
