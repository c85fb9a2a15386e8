// Skeleton teleoperation overlay (docs/protocol.md, "Skeleton teleoperation"). The scene already
// draws the operator's joints and bones from state.skeleton; this adds what the retargeting made
// of them: a line from each robot point (elbows, wrists) to its target, red for a wrist target
// clamped to the robot's reach, the gaze ray, and a status line (format, frames, calibration, age).

import * as THREE from 'three';

const POINTS = ['left_elbow', 'left_wrist', 'right_elbow', 'right_wrist'];
const FREE = new THREE.Color(0xffd166), CLAMPED = new THREE.Color(0xff5e5e);

export class SkeletonOverlay {
  /** anchor: the element after which the status line goes (the sensors panel's skeleton status). */
  constructor(view, anchor) {
    this.view = view;
    this.statusEl = document.createElement('div');
    this.statusEl.id = 'skeleton-detail';
    this.statusEl.className = 'dim small';
    if (anchor) anchor.after(this.statusEl);
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(new Float32Array((POINTS.length + 1) * 6), 3).setUsage(THREE.DynamicDrawUsage));
    g.setAttribute('color', new THREE.BufferAttribute(new Float32Array((POINTS.length + 1) * 6), 3).setUsage(THREE.DynamicDrawUsage));
    g.setDrawRange(0, 0);
    this.lines = new THREE.LineSegments(g, new THREE.LineBasicMaterial({ vertexColors: true, depthTest: false, transparent: true }));
    this.lines.frustumCulled = false;
    this.lines.renderOrder = 7;
    this.lines.visible = false; // while empty (an empty draw call still costs its state changes)
    view.scene.add(this.lines);
    this.segments = 0;
    this.frames = 0;
    this.text = '';
  }

  /** Every state frame: s.skeleton is present while a stream drives the robot. */
  onState(s) {
    const sk = s.skeleton;
    const g = this.lines.geometry;
    if (!sk) {
      if (this.segments) { g.setDrawRange(0, 0); this.segments = 0; this.lines.visible = false; }
      if (this.text) { this.statusEl.textContent = ''; this.text = ''; }
      this.frames = 0;
      return;
    }
    const task = s.targets && s.targets.skeleton;
    const pos = g.attributes.position.array, col = g.attributes.color.array;
    let n = 0;
    const seg = (a, b, c) => {
      pos.set(a, n * 6); pos.set(b, n * 6 + 3);
      col.set([c.r, c.g, c.b, c.r, c.g, c.b], n * 6);
      n++;
    };
    for (const p of POINTS) {
      const target = sk.targets[p], current = task && task.current && task.current[p];
      if (!target || !current) continue;
      seg(current, target, sk.clamped && sk.clamped[p] ? CLAMPED : FREE);
    }
    const head = sk.joints && sk.joints.nose;
    if (sk.gaze && head) seg(head, sk.gaze, FREE);
    g.setDrawRange(0, 2 * n);
    this.lines.visible = n > 0;
    g.attributes.position.needsUpdate = true;
    g.attributes.color.needsUpdate = true;
    this.segments = n;
    this.frames = sk.frames;
    const age = Math.max(0, s.stamp - sk.received);
    const text = `${sk.format}${sk.source ? ' (' + sk.source + ')' : ''} · ${sk.frames} frames · ` +
      `${sk.calibrated ? 'T-pose calibrated' : 'median lengths'}${sk.torso ? '' : ' · no torso'} · ${(age * 1000).toFixed(0)} ms`;
    if (text !== this.text) {
      this.statusEl.textContent = text;
      this.text = text;
    }
  }

  /** For tests: how many target lines are drawn. */
  lineCount() { return this.segments; }
}
