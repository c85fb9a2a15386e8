// Frame-rate benchmark of the dashboard with the bundled robot and the full collision matrix
// streaming (every pair evaluated and drawn, link frames on, the page holding the operator role),
// in headless Debian Chromium. For each configuration it reports the frame rate, the page's JS per
// frame, draw calls and triangles, and where a frame's time goes: JS submission, the GPU process
// drawing the WebGL frame (a synchronous 1-pixel readPixels after a render), and the rest (the
// page's compositing and the browser's frame pacing).
//   node tests/browser/fps_bench.mjs [--seconds 10] [--window 1600x1000,800x500] [--dpr 1,2]
//        [--pixel-ratio 1,0.5,0.25] [--flags='--a,--b;--c'] [--control] [--web-root DIR]
//        [--query 'alpha=1;antialias=1']
// --pixel-ratio is the 3-D view's resolution relative to the window's device pixels; --flags are
// extra Chromium flags, ';' between the sets to compare; --web-root serves another web/ (e.g. an
// older checkout, for a before/after comparison; it may lack ?pixelRatio and renderCost); --query
// adds page query parameters (docs/dashboard.md, Resolution), ';' between the sets to compare.
// --control adds, per window size, a page that only clears a WebGL canvas of the same size every
// frame: the floor the browser itself sets. Writes build/test-artifacts/dashboard-fps.json.
// Not part of the test run (docs/dashboard.md, docs/benchmarks.md); run it on a quiet machine.
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { openDashboard, launchBrowser, sleep, artifacts } from './server.mjs';
import { fullMatrix } from './workload.mjs';

const arg = (name, dflt) => {
  const i = process.argv.findIndex((a) => a === `--${name}` || a.startsWith(`--${name}=`));
  if (i < 0) return dflt;
  const a = process.argv[i];
  return a.includes('=') ? a.slice(a.indexOf('=') + 1) : process.argv[i + 1];
};
const SECONDS = Number(arg('seconds', 10));
const windows = arg('window', '1600x1000').split(',').map((s) => s.split('x').map(Number));
const dprs = arg('dpr', '1').split(',').map(Number);
const ratios = arg('pixel-ratio', '1,0.5,0.25').split(',').map(Number);
const flagSets = arg('flags', '') === '' ? [[]] : arg('flags').split(';').map((s) => s.split(',').filter(Boolean));
const control = process.argv.includes('--control');
// another web root (e.g. an older checkout's web/, for a before/after comparison)
const webRoot = arg('web-root', null);
const queries = arg('query', '').split(';');

async function measureDashboard(win, dpr, ratio, flags, extraQuery) {
  const session = await openDashboard({
    server: { extra: ['--max-commands-per-second', '5000', ...(webRoot ? ['--web-root', path.resolve(webRoot)] : [])] },
    browser: { viewport: { width: win[0], height: win[1] }, deviceScaleFactor: dpr, args: flags },
    // rendering every animation frame at a fixed resolution (no dynamic resolution)
    query: `?continuous=1&pixelRatio=${ratio * dpr}${extraQuery ? '&' + extraQuery : ''}`,
  });
  try {
    const { page } = session;
    await fullMatrix(page, session.server.url);
    await sleep(3000);
    const c0 = session.browser.cpuTimes();
    const p0 = await page.evaluate(() => window.capstack.perf());
    const t0 = Date.now();
    await sleep(SECONDS * 1000);
    const p1 = await page.evaluate(() => window.capstack.perf());
    const wall = (Date.now() - t0) / 1000;
    const c1 = session.browser.cpuTimes();
    const cost = await page.evaluate(() => (window.capstack.renderCost ? window.capstack.renderCost(30)
      : { submitMs: NaN, gpuMs: NaN, width: document.querySelector('#view canvas').width, height: document.querySelector('#view canvas').height }));
    const frames = p1.frames - p0.frames;
    const fps = frames / wall;
    const js = (p1.workTotal - p0.workTotal) / frames;
    const other = ((p1.busyTotal - p0.busyTotal) - (p1.workTotal - p0.workTotal)) / wall / 60;
    return {
      kind: 'dashboard', window: win.join('x'), dpr, pixelRatio: ratio * dpr, canvas: `${cost.width}x${cost.height}`, flags, query: extraQuery,
      pairs: await page.evaluate(() => window.capstack.pairLineCount()),
      fps, jsMsPerFrame: js, jsP95: p1.work.p95, otherJsMsPer60th: other, draws: p1.calls, triangles: p1.triangles, lines: p1.lines,
      cpuMsPerFrame: Object.fromEntries(Object.keys(c1).map((k) => [k, (c1[k] - (c0[k] || 0)) / frames]).filter(([, v]) => v > 0.05)),
      submitMs: cost.submitMs, gpuMsPerWebglFrame: cost.gpuMs, frameMs: 1000 / fps, errors: session.errors.slice(),
      renderer: await page.evaluate(() => {
        const gl = document.querySelector('#view canvas').getContext('webgl2');
        const e = gl.getExtension('WEBGL_debug_renderer_info');
        return String(gl.getParameter(e ? e.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
      }),
    };
  } finally {
    await session.close();
  }
}

/** A page with nothing but a WebGL canvas of the dashboard's view size, cleared every frame. */
async function measureControl(win, dpr, flags) {
  const browser = await launchBrowser({ viewport: { width: win[0], height: win[1] }, deviceScaleFactor: dpr, args: flags });
  try {
    const page = browser.context.pages()[0] || (await browser.context.newPage());
    await page.setContent('<body style="margin:0;background:#0f141b"><canvas id="c"></canvas></body>');
    const c0 = browser.cpuTimes();
    const r = await page.evaluate(async ({ seconds, win }) => {
      const c = document.getElementById('c');
      // about the dashboard's 3-D view: the window less the side panel and the top bar
      const w = Math.round(win[0] * 0.76), h = Math.round(win[1] * 0.75);
      c.style.width = `${w}px`; c.style.height = `${h}px`;
      c.width = Math.round(w * devicePixelRatio); c.height = Math.round(h * devicePixelRatio);
      const gl = c.getContext('webgl2');
      let n = 0, k = 0;
      await new Promise((resolve) => {
        const t0 = performance.now();
        const f = () => {
          gl.clearColor((k++ % 60) / 60, 0.1, 0.2, 1);
          gl.clear(gl.COLOR_BUFFER_BIT);
          n++;
          if (performance.now() - t0 < seconds * 1000) requestAnimationFrame(f); else resolve();
        };
        requestAnimationFrame(f);
      });
      return { canvas: `${c.width}x${c.height}`, fps: n / seconds, frames: n };
    }, { seconds: SECONDS, win });
    const c1 = browser.cpuTimes();
    const cpuMsPerFrame = Object.fromEntries(Object.keys(c1).map((k) => [k, (c1[k] - (c0[k] || 0)) / r.frames]).filter(([, v]) => v > 0.05));
    return { kind: 'control (clear only)', window: win.join('x'), dpr, flags, ...r, cpuMsPerFrame };
  } finally {
    await browser.close();
  }
}

const cpuText = (c) => Object.entries(c).map(([k, v]) => `${k} ${v.toFixed(1)} ms`).join(', ');
const results = [];
const load = () => os.loadavg().map((x) => x.toFixed(2)).join(' ');
console.log(`# dashboard fps benchmark, ${SECONDS} s per configuration, ${os.cpus().length} cores, load average ${load()}`);
for (const flags of flagSets) {
  for (const win of windows) {
    for (const dpr of dprs) {
      if (control) {
        const r = await measureControl(win, dpr, flags);
        results.push(r);
        console.log(`${r.kind.padEnd(22)} window ${r.window} dpr ${dpr} canvas ${r.canvas.padEnd(10)} ${r.fps.toFixed(1).padStart(5)} fps  CPU per frame ${cpuText(r.cpuMsPerFrame)}  ${flags.join(' ')}`);
      }
      for (const ratio of ratios) for (const q of queries) {
        const r = await measureDashboard(win, dpr, ratio, flags, q);
        r.load = load();
        results.push(r);
        console.log(`dashboard              window ${r.window} dpr ${dpr} canvas ${r.canvas.padEnd(10)} ${r.fps.toFixed(1).padStart(5)} fps` +
          `  frame ${r.frameMs.toFixed(1)} ms: JS ${r.jsMsPerFrame.toFixed(2)} (p95 ${r.jsP95.toFixed(1)}) + other JS ${r.otherJsMsPer60th.toFixed(2)} per 1/60 s;` +
          ` WebGL raster ${r.gpuMsPerWebglFrame.toFixed(1)} ms; CPU per frame ${cpuText(r.cpuMsPerFrame)}; ${r.draws} draws, ${r.triangles} triangles, ${r.lines} lines; load ${r.load}  ${flags.join(' ')}${q ? ' ?' + q : ''}` +
          (r.errors.length ? `  ERRORS: ${r.errors.join(' | ')}` : ''));
      }
    }
  }
}
fs.mkdirSync(artifacts, { recursive: true });
fs.writeFileSync(path.join(artifacts, 'dashboard-fps.json'), JSON.stringify({ seconds: SECONDS, cores: os.cpus().length, results }, null, 2));
