// Starts the real capstack-server for the browser tests and launches Debian's Chromium through
// playwright-core (no downloaded browsers).
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

export const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
export const artifacts = process.env.CAPSTACK_TEST_ARTIFACTS || path.join(root, 'build/test-artifacts');

export function serverBinary() {
  const candidates = [process.env.CAPSTACK_SERVER, path.join(root, 'build/release/bin/capstack-server'),
    path.join(root, 'build/web/bin/capstack-server')].filter(Boolean);
  const found = candidates.find((p) => fs.existsSync(p));
  if (!found) throw new Error(`capstack-server not found (tried ${candidates.join(', ')}); build it or set CAPSTACK_SERVER`);
  return found;
}

/** Starts the server on a free port (--port 0, read back from its banner); `webRoot`: the
 *  dashboard's folder (web/ by default). */
export function startServer({ port = 0, extra = [], webRoot = path.join(root, 'web') } = {}) {
  const bin = serverBinary();
  // The bundled scenario unless the test starts the server on a URDF of its own (--urdf).
  const scenario = extra.includes('--urdf') ? [] : ['--scenario', path.join(root, 'models/reemh/scenario.json')];
  const args = ['--port', String(port), '--bind', '127.0.0.1', '--web-root', webRoot, ...scenario, ...extra];
  const proc = spawn(bin, args, { cwd: root, stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '';
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => { proc.kill('SIGKILL'); reject(new Error(`server did not start:\n${out}`)); }, 20000);
    const onData = (d) => {
      out += d.toString();
      const m = out.match(/listening on (https?):\/\/([^/\s]+)\//); // https with --tls-*
      if (m) {
        clearTimeout(timer);
        const [, scheme, host] = m;
        resolve({
          proc, url: `${scheme}://${host}/`, port: Number(host.split(':').pop()), log: () => out,
          stop: () => new Promise((res) => {
            if (proc.exitCode !== null) return res(proc.exitCode);
            proc.once('exit', (code) => res(code));
            proc.kill('SIGTERM');
            setTimeout(() => proc.kill('SIGKILL'), 5000).unref();
          }),
        });
      }
    };
    proc.stdout.on('data', onData);
    proc.stderr.on('data', (d) => { out += d.toString(); });
    proc.once('exit', (code) => { clearTimeout(timer); reject(new Error(`server exited (${code}):\n${out}`)); });
  });
}

/** Headless Debian Chromium with the flags the browser tests need; `viewport`, `deviceScaleFactor`
 *  and `args` (extra Chromium flags) for the frame-rate benchmark. */
export async function launchBrowser({ viewport = { width: 1600, height: 1000 }, deviceScaleFactor = 1, args = [] } = {}) {
  const { chromium } = await import(path.join(root, 'web/node_modules/playwright-core/index.mjs'));
  const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'capstack-chromium-'));
  const context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    viewport,
    deviceScaleFactor,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
      '--no-first-run', '--enable-unsafe-swiftshader', '--enable-precise-memory-info', ...args],
  });
  return {
    context,
    cpuTimes: () => chromiumCpuTimes(userDataDir),
    close: async () => {
      await context.close();
      fs.rmSync(userDataDir, { recursive: true, force: true });
    },
  };
}

/** CPU time [ms] used so far by this browser's processes, by type (browser, renderer, gpu-process,
 *  utility...), from /proc (Linux): the processes whose command line names its profile folder. */
function chromiumCpuTimes(userDataDir) {
  const out = {};
  const tick = 1000 / 100; // USER_HZ
  for (const pid of fs.readdirSync('/proc')) {
    if (!/^\d+$/.test(pid)) continue;
    try {
      // (children rewrite their command line into one space-separated string: match as text)
      const cmd = fs.readFileSync(`/proc/${pid}/cmdline`, 'utf8').replace(/\0/g, ' ');
      if (!cmd.includes(`--user-data-dir=${userDataDir} `)) continue;
      const type = /--type=(\S+)/.exec(cmd)?.[1] ?? 'browser';
      const stat = fs.readFileSync(`/proc/${pid}/stat`, 'utf8');
      const f = stat.slice(stat.lastIndexOf(')') + 2).split(' ');
      out[type] = (out[type] || 0) + (Number(f[11]) + Number(f[12])) * tick; // utime + stime
    } catch { /* the process went away */ }
  }
  return out;
}

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

/** Polls fn until it returns something truthy (and returns that); throws after `timeout` ms. */
export async function until(fn, what, timeout = 15000, poll = 50) {
  const t0 = Date.now();
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() - t0 > timeout) throw new Error(`timed out waiting for ${what}`);
    await sleep(poll);
  }
}

/** The common start of every browser test: the real server, Chromium, the dashboard loaded and
 *  ready. Console errors, uncaught exceptions and failed requests are collected in `errors`.
 *  `server` and `browser` are options of startServer and launchBrowser; `query` of the page's URL. */
export async function openDashboard({ server: serverOptions = {}, browser: browserOptions = {}, query = '', readyTimeout = 30000 } = {}) {
  fs.mkdirSync(artifacts, { recursive: true });
  const session = { server: null, browser: null, page: null, errors: [] };
  session.server = await startServer(serverOptions);
  session.browser = await launchBrowser(browserOptions);
  const page = session.page = session.browser.context.pages()[0] || (await session.browser.context.newPage());
  page.on('console', (m) => { if (m.type() === 'error') session.errors.push(m.text()); });
  page.on('pageerror', (e) => session.errors.push(`pageerror: ${e.message}`));
  page.on('requestfailed', (r) => session.errors.push(`request failed: ${r.url()}`));
  await page.goto(session.server.url + query, { waitUntil: 'load' });
  await until(() => page.evaluate(() => window.capstack && window.capstack.ready()), 'the dashboard to be ready', readyTimeout);
  /** Closes the browser and stops the server; resolves with the server's exit code. */
  session.close = async () => {
    if (session.browser) await session.browser.close();
    return session.server ? session.server.stop() : 0;
  };
  return session;
}
