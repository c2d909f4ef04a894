#!/usr/bin/env node
// Opens a tagtwin twin (index.html) in headless Chromium as a person would,
// and checks it: the scene gets ready, every tag has a marker, a real click
// on a marker shows that tag's EPC in the panel, no console errors, no
// request leaves file://. Measures the frame rate, saves a screenshot, and
// validates twin.glb with the Khronos glTF validator when given.
//
//   node check_twin.mjs --html /abs/index.html --screenshot /abs/out.png
//        [--glb /abs/twin.glb] [--chromium /usr/bin/chromium] [--fps-ms 2000]
//        [--timeout-ms 120000] [--expect-tags N] [--width 1280] [--height 800]
//
// Prints one JSON object on stdout; exit code 0 only if "ok" is true.
// See README.md beside this file.

import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { pathToFileURL } from 'node:url';
import { createRequire } from 'node:module';

const USAGE = 'usage: node check_twin.mjs --html /abs/index.html --screenshot /abs/out.png [--glb /abs/twin.glb] ' +
  '[--chromium /usr/bin/chromium] [--fps-ms 2000] [--timeout-ms 120000] [--expect-tags N] [--width 1280] [--height 800]';

/** Chromium flags: headless, nothing phoning home, WebGL on SwiftShader (CPU). */
const CHROMIUM_ARGS = [
  '--headless',
  '--no-sandbox',
  '--disable-gpu',
  '--disable-quic',
  '--no-first-run',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--use-angle=swiftshader',
  '--enable-unsafe-swiftshader',
  '--ignore-gpu-blocklist',
];

const result = {
  ok: false,
  markerCount: null,
  tagCount: null,
  clickedEpc: null,
  clickAt: null,
  panelText: null,
  panelHasEpc: false,
  fps: null,
  frameStats: null,
  loadMs: null,
  timings: null,
  webgl: null,
  browser: null,
  consoleErrors: [],
  externalRequests: [],
  glb: null,
  screenshot: null,
  error: null,
};

function parseArgs(argv) {
  const known = new Set(['html', 'screenshot', 'glb', 'chromium', 'fps-ms', 'timeout-ms', 'expect-tags', 'width', 'height']);
  const out = {};
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    if (a === '-h' || a === '--help') { process.stderr.write(USAGE + '\n'); process.exit(2); }
    const m = /^--([a-z-]+)(?:=(.*))?$/.exec(a);
    if (!m || !known.has(m[1])) throw new Error(`unknown argument ${JSON.stringify(a)}; ${USAGE}`);
    const v = m[2] !== undefined ? m[2] : argv[++i];
    if (v === undefined) throw new Error(`--${m[1]} needs a value; ${USAGE}`);
    out[m[1]] = v;
  }
  const num = (k, d) => {
    if (out[k] === undefined) return d;
    const n = Number(out[k]);
    if (!Number.isFinite(n) || n < 0) throw new Error(`--${k} must be a non-negative number, got ${JSON.stringify(out[k])}`);
    return n;
  };
  if (!out.html) throw new Error(`--html is required; ${USAGE}`);
  if (!out.screenshot) throw new Error(`--screenshot is required; ${USAGE}`);
  return {
    html: path.resolve(out.html),
    screenshot: path.resolve(out.screenshot),
    glb: out.glb ? path.resolve(out.glb) : null,
    chromium: out.chromium || process.env.CHROMIUM || '/usr/bin/chromium',
    fpsMs: num('fps-ms', 2000),
    timeoutMs: num('timeout-ms', 120000),
    expectTags: out['expect-tags'] === undefined ? null : num('expect-tags', 0),
    width: num('width', 1280),
    height: num('height', 800),
  };
}

function finish(code) {
  process.stdout.write(JSON.stringify(result) + '\n');
  process.exit(code);
}

const isLocal = (url) => url.startsWith('file:') || url.startsWith('data:') || url.startsWith('blob:') || url.startsWith('about:');

async function validateGlb(file) {
  const require = createRequire(import.meta.url);
  const validator = require('gltf-validator');
  const bytes = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: (uri) => Promise.reject(new Error(`twin.glb refers to an external resource ${uri}; a .glb must be self-contained`)),
  });
  const issues = report.issues || {};
  return {
    errors: issues.numErrors ?? 0,
    warnings: issues.numWarnings ?? 0,
    infos: issues.numInfos ?? 0,
    hints: issues.numHints ?? 0,
    messages: (issues.messages || []).slice(0, 8).map((m) => `${['error', 'warning', 'info', 'hint'][m.severity] ?? m.severity} ${m.code}: ${m.message}${m.pointer ? ` (${m.pointer})` : ''}`),
    info: report.info ? { version: report.info.version, generator: report.info.generator, drawCallCount: report.info.drawCallCount, totalVertexCount: report.info.totalVertexCount } : null,
  };
}

async function main() {
  let opts;
  try {
    opts = parseArgs(process.argv.slice(2));
  } catch (e) {
    result.error = e.message;
    return finish(2);
  }
  if (!fs.existsSync(opts.html)) { result.error = `--html ${opts.html} does not exist`; return finish(1); }
  if (!fs.existsSync(opts.chromium)) {
    result.error = `Chromium not found at ${opts.chromium}: install it (apt-get install -y chromium) or pass --chromium PATH`;
    return finish(1);
  }
  if (opts.glb && !fs.existsSync(opts.glb)) { result.error = `--glb ${opts.glb} does not exist`; return finish(1); }

  // Whatever happens, never hang: a stuck browser still yields one JSON line.
  const watchdog = setTimeout(() => {
    result.error = result.error || `timed out after ${Math.round((2 * opts.timeoutMs + 60000) / 1000)} s`;
    finish(1);
  }, 2 * opts.timeoutMs + 60000);
  watchdog.unref();

  let chromium;
  try {
    ({ chromium } = await import('playwright-core'));
  } catch (e) {
    result.error = `playwright-core is not installed: run npm ci in ${path.dirname(new URL(import.meta.url).pathname)} (${e.message})`;
    return finish(1);
  }

  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'tagtwin-chromium-'));
  let context = null;
  let page = null;
  try {
    context = await chromium.launchPersistentContext(profile, {
      executablePath: opts.chromium,
      headless: true,
      args: CHROMIUM_ARGS,
      viewport: { width: opts.width, height: opts.height },
      deviceScaleFactor: 1,
      offline: true,
      timeout: 60000,
    });
    result.browser = context.browser()?.version() ?? null;
    // Anything that is not a local URL is recorded and refused.
    await context.route((url) => !isLocal(url.href), (route) => {
      const url = route.request().url();
      if (!result.externalRequests.includes(url)) result.externalRequests.push(url);
      return route.abort('blockedbyclient');
    });
    page = context.pages()[0] || await context.newPage();
    page.on('request', (req) => {
      const url = req.url();
      if (!isLocal(url) && !result.externalRequests.includes(url)) result.externalRequests.push(url);
    });
    page.on('websocket', (ws) => result.externalRequests.push(ws.url()));
    page.on('console', (msg) => {
      if (msg.type() === 'error') result.consoleErrors.push(msg.text());
    });
    page.on('pageerror', (err) => result.consoleErrors.push(`uncaught: ${err.message}`));
    page.on('crash', () => { result.error = result.error || 'the page crashed'; });

    const url = pathToFileURL(opts.html).href;
    await page.goto(url, { waitUntil: 'load', timeout: opts.timeoutMs });
    try {
      await page.waitForFunction(() => window.tagtwin && (window.tagtwin.ready || window.tagtwin.error), null, { timeout: opts.timeoutMs, polling: 100 });
    } catch {
      const has = await page.evaluate(() => typeof window.tagtwin).catch(() => 'unknown');
      throw new Error(`window.tagtwin.ready did not become true within ${opts.timeoutMs} ms` +
        (has === 'undefined' ? ' (window.tagtwin is not defined: is this a tagtwin index.html?)' : ''));
    }
    const state = await page.evaluate(() => ({
      ready: window.tagtwin.ready,
      error: window.tagtwin.error,
      loadMs: window.tagtwin.loadMs,
      timings: window.tagtwin.timings,
      markerCount: window.tagtwin.markerCount,
      tagCount: window.tagtwin.tagCount,
    }));
    if (state.error) throw new Error(`the viewer reports: ${state.error}`);
    Object.assign(result, { loadMs: state.loadMs, timings: state.timings, markerCount: state.markerCount, tagCount: state.tagCount });
    result.webgl = await page.evaluate(() => {
      const gl = document.createElement('canvas').getContext('webgl2');
      if (!gl) return null;
      const ext = gl.getExtension('WEBGL_debug_renderer_info');
      const r = ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
      gl.getExtension('WEBGL_lose_context')?.loseContext();
      return r;
    });

    if (state.tagCount > 0) {
      // A tag whose marker is on screen, not under an overlay, and that a click there picks.
      const target = await page.evaluate(() => {
        const t = window.tagtwin, epcs = t.epcs();
        const step = Math.max(1, Math.floor(epcs.length / 3000));
        let fallback = null;
        for (let k = 0; k < epcs.length; k += step) {
          const p = t.screenPosition(epcs[k]);
          if (!p) continue;
          if (t.pickAt(p.x, p.y) === epcs[k]) return { epc: epcs[k], x: p.x, y: p.y };
          fallback = fallback || { epc: epcs[k], x: p.x, y: p.y };
        }
        return fallback;
      });
      if (!target) throw new Error(`none of the ${state.tagCount} tag markers is visible on screen after loading`);
      result.clickedEpc = target.epc;
      result.clickAt = { x: Math.round(target.x * 10) / 10, y: Math.round(target.y * 10) / 10 };
      await page.mouse.click(target.x, target.y);
      try {
        await page.waitForFunction((epc) => document.getElementById('tag-panel')?.textContent.includes(epc), target.epc, { timeout: 10000, polling: 50 });
      } catch { /* reported through panelHasEpc */ }
      result.panelText = await page.evaluate(() => document.getElementById('tag-panel')?.innerText ?? null);
      result.panelHasEpc = !!result.panelText && result.panelText.includes(target.epc);
    }

    if (opts.fpsMs > 0) {
      const stats = await page.evaluate((ms) => window.tagtwin.frameStats(ms), opts.fpsMs);
      result.fps = stats.fps;
      result.frameStats = stats;
    }
    // The picture shows the full twin: wait until a frame without level of detail is on screen.
    await page.evaluate(() => Promise.race([window.tagtwin.settled(), new Promise((r) => setTimeout(r, 30000))]));
    fs.mkdirSync(path.dirname(opts.screenshot), { recursive: true });
    await page.screenshot({ path: opts.screenshot, fullPage: true });
    result.screenshot = opts.screenshot;
  } catch (e) {
    result.error = result.error || (e && e.message ? e.message.split('\n')[0] : String(e));
    // A picture of the failure helps more than none.
    if (page && !result.screenshot) {
      try {
        fs.mkdirSync(path.dirname(opts.screenshot), { recursive: true });
        await page.screenshot({ path: opts.screenshot, fullPage: true, timeout: 20000 });
        result.screenshot = opts.screenshot;
      } catch { /* the error above is what matters */ }
    }
  } finally {
    if (context) await context.close().catch(() => {});
    fs.rmSync(profile, { recursive: true, force: true });
  }

  if (opts.glb) {
    try {
      result.glb = await validateGlb(opts.glb);
    } catch (e) {
      result.glb = { errors: 1, warnings: 0, messages: [`the validator could not read ${opts.glb}: ${e && e.message ? e.message : e}`] };
    }
  }

  const problems = [];
  if (result.error) problems.push(result.error);
  if (result.tagCount !== null && result.markerCount !== result.tagCount) problems.push(`markerCount ${result.markerCount} != tagCount ${result.tagCount}`);
  if (opts.expectTags !== null && result.markerCount !== opts.expectTags) problems.push(`markerCount ${result.markerCount} != --expect-tags ${opts.expectTags}`);
  if (result.tagCount > 0 && !result.panelHasEpc) problems.push(`the tag panel does not show the clicked EPC ${result.clickedEpc}`);
  if (result.consoleErrors.length) problems.push(`${result.consoleErrors.length} console errors`);
  if (result.externalRequests.length) problems.push(`${result.externalRequests.length} requests to non-file URLs`);
  if (result.glb && result.glb.errors > 0) problems.push(`twin.glb: ${result.glb.errors} validation errors`);
  if (!result.screenshot) problems.push('no screenshot');
  result.ok = problems.length === 0;
  if (!result.ok && !result.error) result.error = problems.join('; ');
  finish(result.ok ? 0 : 1);
}

main().catch((e) => {
  result.error = result.error || `check_twin crashed: ${e && e.stack ? e.stack : e}`;
  finish(1);
});
