// Skeleton overlay and camera image with detected tags. Protocol 1 carries neither yet
// (skeleton_frame / binary images answer not_supported), so both show "no stream" until data
// arrives. Accepted shapes (docs/dashboard.md, "Sensors"):
//   state.skeleton or {"type":"skeleton", "joints": {name: [x,y,z]}, "bones": [[a, b], ...]}
//   {"type":"image", "width", "height", "format": "jpeg"|"png", "data": base64,
//    "tags": [{"id": 3, "corners": [[u,v] x4]}]}

const STALE_AFTER = 1.0; // s without data -> "no stream" again

export class SensorsPanel {
  constructor(view) {
    this.view = view;
    this.canvas = document.getElementById('camera');
    this.ctx = this.canvas.getContext('2d');
    this.skeletonAt = 0;
    this.imageAt = 0;
    this.cameraAt = 0; // the last image of the scenario's cameras (camera_view.js) drawn
    this.cameraWasLive = false;
    this.decoding = false;
    this.drawEmpty();
    setInterval(() => this.checkStale(), 500);
  }

  drawEmpty() {
    const { ctx, canvas } = this;
    ctx.fillStyle = '#0d131a';
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.fillStyle = '#4a5a6c';
    ctx.font = '14px system-ui, sans-serif';
    ctx.textAlign = 'center';
    ctx.textBaseline = 'middle';
    ctx.fillText('no stream', canvas.width / 2, canvas.height / 2);
  }

  onState(s) {
    if (s.skeleton) this.gotSkeleton(s.skeleton);
  }

  onMessage(msg) {
    if (msg.type === 'skeleton') {
      this.gotSkeleton(msg);
      this.view.updateSkeleton(msg);
    } else if (msg.type === 'image') this.gotImage(msg);
  }

  gotSkeleton(sk) {
    this.skeletonAt = performance.now();
    const n = sk.joints ? Object.keys(sk.joints).length : 0;
    const el = document.getElementById('skeleton-status');
    el.textContent = `${n} joints, live`;
    el.className = '';
    this.summary();
  }

  async gotImage(msg) {
    if (this.decoding || !msg.data) return; // drop frames while one decodes (latest wins)
    this.decoding = true;
    try {
      const bin = Uint8Array.from(atob(msg.data), (c) => c.charCodeAt(0));
      const bmp = await createImageBitmap(new Blob([bin], { type: `image/${msg.format || 'jpeg'}` }));
      const { ctx, canvas } = this;
      if (canvas.width !== bmp.width || canvas.height !== bmp.height) {
        canvas.width = bmp.width;
        canvas.height = bmp.height;
      }
      ctx.drawImage(bmp, 0, 0);
      bmp.close();
      ctx.lineWidth = Math.max(2, canvas.width / 200);
      ctx.font = `${Math.max(12, canvas.width / 30)}px system-ui, sans-serif`;
      for (const tag of msg.tags || []) {
        const c = tag.corners;
        if (!c || c.length < 4) continue;
        ctx.strokeStyle = '#ffd166';
        ctx.beginPath();
        ctx.moveTo(c[0][0], c[0][1]);
        for (let k = 1; k < 4; k++) ctx.lineTo(c[k][0], c[k][1]);
        ctx.closePath();
        ctx.stroke();
        ctx.fillStyle = '#ffd166';
        ctx.fillText(`#${tag.id}`, c[0][0] + 4, c[0][1] - 4);
      }
      this.imageAt = performance.now();
      const el = document.getElementById('camera-status');
      el.textContent = `${bmp.width}×${bmp.height}, ${(msg.tags || []).length} tags`;
      el.className = 'dim small';
      this.summary();
    } catch {
      // undecodable image: keep the previous one
    } finally {
      this.decoding = false;
    }
  }

  /** camera_view.js drew an image of a scenario camera (GET /api/cameras/<name>/image). */
  cameraImage() {
    this.cameraAt = performance.now();
    this.cameraWasLive = true;
    this.summary();
  }

  checkStale() {
    const now = performance.now();
    if (this.cameraAt && now - this.cameraAt > 3 * STALE_AFTER * 1000) { // posted images come sporadically
      this.cameraAt = 0;
      this.summary();
    }
    if (this.skeletonAt && now - this.skeletonAt > STALE_AFTER * 1000) {
      this.skeletonAt = 0;
      const el = document.getElementById('skeleton-status');
      el.textContent = 'no stream';
      el.className = 'nostream';
      this.view.updateSkeleton(null);
      this.summary();
    }
    if (this.imageAt && now - this.imageAt > STALE_AFTER * 1000) {
      this.imageAt = 0;
      const el = document.getElementById('camera-status');
      el.textContent = 'no stream';
      el.className = 'nostream';
      this.drawEmpty();
      this.summary();
    }
  }

  summary() {
    const parts = [];
    if (this.skeletonAt) parts.push('skeleton');
    if (this.imageAt || this.cameraAt) parts.push('camera');
    document.getElementById('sensor-summary').textContent = parts.length ? parts.join(' + ') + ' live'
      : this.cameraWasLive ? 'camera: no new image' : 'no stream';
  }
}
