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

/** Starts the server on a free port (--port 0, read back from its banner). */
export function startServer({ port = 0, extra = [] } = {}) {
  const bin = serverBinary();
  const args = ['--port', String(port), '--bind', '127.0.0.1', '--web-root', path.join(root, 'web'),
    '--scenario', path.join(root, 'models/reemh/scenario.json'), ...extra];
  const proc = spawn(bin, args, { cwd: root, stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '';
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => { proc.kill('SIGKILL'); reject(new Error(`server did not start:\n${out}`)); }, 20000);
    const onData = (d) => {
      out += d.toString();
      const m = out.match(/listening on http:\/\/([^/\s]+)\//);
      if (m) {
        clearTimeout(timer);
        resolve({
          proc, url: `http://${m[1]}/`, port: Number(m[1].split(':').pop()), log: () => out,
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

export async function launchBrowser() {
  const { chromium } = await import(path.join(root, 'web/node_modules/playwright-core/index.mjs'));
  const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'capstack-chromium-'));
  const context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    viewport: { width: 1600, height: 1000 },
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
      '--no-first-run', '--enable-unsafe-swiftshader', '--enable-precise-memory-info'],
  });
  return {
    context,
    close: async () => {
      await context.close();
      fs.rmSync(userDataDir, { recursive: true, force: true });
    },
  };
}
