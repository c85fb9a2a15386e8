// Camera image with the detected AprilTags drawn on it (docs/markers.md, docs/dashboard.md).
// The state frame's `perception.cameras` says which frame each camera processed last and where its
// tags are; the image itself comes from GET /api/cameras/<camera>/image, fetched when the frame
// count changes (one request in flight, at most ~8 per second). Corners are in AprilTag's pixel
// convention ((0,0) = corner of the first pixel), which is also the canvas's.

const MIN_INTERVAL_MS = 120;
const ROLE_COLOURS = { obstacle: '#ff6b6b', gaze: '#5eb1ff', grasp: '#7fdbca' };

export class CameraView {
  constructor() {
    this.canvas = document.getElementById('camera');
    this.status = document.getElementById('camera-status');
    this.ctx = this.canvas ? this.canvas.getContext('2d') : null;
    this.camera = null;      // name of the camera shown
    this.shownFrame = -1;    // perception frame count of the image shown
    this.fetching = false;
    this.lastFetch = 0;
    this.drawn = 0;          // images drawn (test hook)
    this.tagsDrawn = 0;
    this.roles = new Map();  // object name -> role
    this.stale = [];         // names of stale marker objects
    window.capstackCamera = Object.freeze({
      stats: () => ({ camera: this.camera, frame: this.shownFrame, drawn: this.drawn, tags: this.tagsDrawn,
        width: this.canvas?.width ?? 0, height: this.canvas?.height ?? 0 }),
    });
  }

  onState(s) {
    const p = s.perception;
    if (!p || !this.ctx) return;
    for (const o of p.objects || []) this.roles.set(o.name, o.role);
    this.stale = (p.objects || []).filter((o) => o.seen && o.stale).map((o) => o.name);
    // Show the camera that processed a frame most recently.
    let cam = null;
    for (const c of p.cameras || []) if (c.frames > 0 && (!cam || c.stamp > cam.stamp)) cam = c;
    if (!cam) return;
    if (cam.name !== this.camera) {
      this.camera = cam.name;
      this.shownFrame = -1;
    }
    const now = performance.now();
    if (cam.frames === this.shownFrame || this.fetching || now - this.lastFetch < MIN_INTERVAL_MS) return;
    this.fetch(cam, now);
  }

  async fetch(cam, now) {
    this.fetching = true;
    this.lastFetch = now;
    try {
      const res = await fetch(`/api/cameras/${encodeURIComponent(cam.name)}/image`, { cache: 'no-store' });
      if (!res.ok) return;
      const bmp = await createImageBitmap(await res.blob());
      this.draw(bmp, cam);
      bmp.close();
      this.shownFrame = cam.frames;
    } catch {
      // keep the previous image; the next state frame retries
    } finally {
      this.fetching = false;
    }
  }

  draw(bmp, cam) {
    const { ctx, canvas } = this;
    if (canvas.width !== bmp.width || canvas.height !== bmp.height) {
      canvas.width = bmp.width;
      canvas.height = bmp.height;
    }
    ctx.drawImage(bmp, 0, 0);
    ctx.lineWidth = Math.max(2, canvas.width / 240);
    ctx.font = `${Math.max(12, canvas.width / 32)}px system-ui, sans-serif`;
    ctx.textBaseline = 'bottom';
    ctx.textAlign = 'left';
    for (const tag of cam.tags || []) {
      const c = tag.corners;
      const colour = (tag.object && ROLE_COLOURS[this.roles.get(tag.object)]) || '#ffd166';
      ctx.strokeStyle = colour;
      ctx.beginPath();
      ctx.moveTo(c[0][0], c[0][1]);
      for (let k = 1; k < 4; k++) ctx.lineTo(c[k][0], c[k][1]);
      ctx.closePath();
      ctx.stroke();
      // The first corner (the tag's bottom-left) marked, so the orientation is visible.
      ctx.fillStyle = colour;
      ctx.fillRect(c[0][0] - 3, c[0][1] - 3, 6, 6);
      const top = c.reduce((a, b) => (b[1] < a[1] ? b : a));
      ctx.fillText(`#${tag.id}${tag.object ? ' ' + tag.object : ''}`, top[0] + 4, top[1] - 4);
    }
    this.drawn++;
    this.onImage?.();
    this.tagsDrawn = (cam.tags || []).length;
    if (this.status) {
      const stale = this.stale.length ? ` — stale: ${this.stale.join(', ')}` : '';
      this.status.textContent = `${cam.name} ${bmp.width}×${bmp.height} px, frame ${cam.frames}, ${this.tagsDrawn} tag${this.tagsDrawn === 1 ? '' : 's'}` +
        `, ${(cam.detect_time * 1e3).toFixed(1)} ms${stale}`;
      this.status.className = 'dim small';
    }
  }
}
