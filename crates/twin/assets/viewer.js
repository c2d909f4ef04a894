/*
 * tagtwin twin viewer: renders the twin JSON (schema "tagtwin-twin/1") that
 * crates/twin writes into index.html, with three.js r160 (global THREE) and
 * THREE.OrbitControls, both inlined before this script.
 *
 * Frames: the data is in the world frame W (metres, z up). The scene keeps W
 * as it is and sets camera.up = (0, 0, 1) before OrbitControls is made, so
 * orbiting keeps z up; no root group is rotated.
 *
 * Cost per frame, whatever the size of the twin: one THREE.Points (cloud),
 * one InstancedMesh for the tag markers and one for the one-sigma
 * ellipsoids, one LineSegments (truth-vs-estimate errors) plus one Points
 * (truth), one Line (trajectory), one LineSegments (zones), and two Points
 * (search matches, selection). Rendering happens on demand (camera moves,
 * toggles), not in a loop.
 *
 * Level of detail: the cloud's points and the ellipsoids' instances are put
 * in a seeded random order at load, so any prefix is a uniform sample. While
 * the camera moves, only a prefix is drawn, sized so that a frame takes about
 * 30 ms (on a GPU that is everything; on a software rasterizer such as
 * headless Chromium's SwiftShader, a fraction); the full twin is drawn again
 * once the camera rests. Tag markers are always all drawn.
 *
 * Test hooks: window.tagtwin (see `api` below).
 */
(function () {
  'use strict';

  /** The test and automation interface, filled in as the twin loads. */
  const api = {
    /** True once the first frame with everything in it was rendered. */
    ready: false,
    /** Why the twin could not be shown, or null. */
    error: null,
    /** performance.now() (ms since navigation start) when ready became true. */
    loadMs: null,
    /** Milliseconds spent in each loading stage. */
    timings: {},
    /** Tags in the data (valid ones). */
    tagCount: 0,
    /** Number of tag marker instances in the scene (0 while tags are hidden). */
    get markerCount() { return 0; },
    /** EPC of the selected tag or null. */
    get selected() { return null; },
    screenPosition() { return null; },
    pickAt() { return null; },
    select() { return false; },
    search() { return 0; },
    frameStats() { return Promise.reject(new Error('the twin is not loaded')); },
  };
  window.tagtwin = api;

  const $ = (id) => document.getElementById(id);
  const escapeHtml = (s) => String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' })[c]);
  const isVec3 = (v) => Array.isArray(v) && v.length === 3 && v.every((x) => typeof x === 'number' && Number.isFinite(x));
  const clamp = (x, lo, hi) => Math.min(hi, Math.max(lo, x));
  const fmtInt = (n) => Number(n).toLocaleString('en-US');
  const fmtM = (x, d = 3) => (Number.isFinite(x) ? x.toFixed(d) : '?');
  const fmtLen = (m) => (m >= 1 ? `${+m.toFixed(2)} m` : m >= 0.01 ? `${+(m * 100).toFixed(1)} cm` : `${+(m * 1000).toFixed(1)} mm`);

  function showMessage(text, kind = 'error') {
    const el = $('message');
    el.textContent = text;
    el.className = kind;
    el.hidden = false;
  }

  function fail(text) {
    api.error = text;
    showMessage(text);
    $('summary').textContent = 'not loaded';
  }

  // ---------------------------------------------------------------- colour

  /** Uncertainty ramp, low to high: green -> yellow -> red (ColorBrewer RdYlGn, reversed). */
  const RAMP = ['#1a9850', '#66bd63', '#a6d96a', '#d9ef8b', '#fee08b', '#fdae61', '#f46d43', '#d73027'];
  const RAMP_RGB = RAMP.map((h) => [1, 3, 5].map((k) => parseInt(h.slice(k, k + 2), 16) / 255));

  function rampRgb(t) {
    const x = clamp(t, 0, 1) * (RAMP_RGB.length - 1);
    const i = Math.min(Math.floor(x), RAMP_RGB.length - 2);
    const f = x - i;
    const a = RAMP_RGB[i], b = RAMP_RGB[i + 1];
    return [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f];
  }

  const rgbCss = (c) => `rgb(${c.map((v) => Math.round(v * 255)).join(',')})`;

  const COLORS = {
    background: 0x15181e,
    cloudGrey: 0x9aa0a8,
    error: 0xff5fd2,
    trajectory: 0x4dd0e1,
    zone: 0x7fb2ff,
    match: 0xffe27a,
    selected: 0xffffff,
  };
  const cssHex = (n) => '#' + n.toString(16).padStart(6, '0');

  /** A number a little above x among 1, 2, 2.5, 5 times a power of ten. */
  function niceCeil(x) {
    if (!(x > 0)) return 0.1;
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= x * 0.999) return m * p;
    return 10 * p;
  }

  // ---------------------------------------------------------------- data

  function decodeBase64(s) {
    if (typeof Uint8Array.fromBase64 === 'function') return Uint8Array.fromBase64(s);
    const bin = atob(s);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }

  const LITTLE_ENDIAN = new Uint8Array(new Uint32Array([1]).buffer)[0] === 1;

  /** Little-endian f32 bytes as a Float32Array (a view when possible). */
  function f32FromBytes(bytes, n) {
    if (LITTLE_ENDIAN && bytes.byteOffset % 4 === 0) return new Float32Array(bytes.buffer, bytes.byteOffset, n);
    const out = new Float32Array(n);
    const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
    for (let i = 0; i < n; i++) out[i] = dv.getFloat32(4 * i, true);
    return out;
  }

  /** Seeded xorshift32 in [0, 1): the same page shows the same sample. */
  function rng(seed) {
    let x = seed >>> 0 || 1;
    return () => {
      x ^= x << 13; x >>>= 0;
      x ^= x >>> 17;
      x ^= x << 5; x >>>= 0;
      return x / 4294967296;
    };
  }

  /** Fisher-Yates on point triples (positions and colours together), in place. */
  function shufflePoints(pos, col, n, rand) {
    for (let i = n - 1; i > 0; i--) {
      const j = Math.floor(rand() * (i + 1));
      if (j === i) continue;
      const a = 3 * i, b = 3 * j;
      for (let k = 0; k < 3; k++) {
        const t = pos[a + k]; pos[a + k] = pos[b + k]; pos[b + k] = t;
        if (col) { const u = col[a + k]; col[a + k] = col[b + k]; col[b + k] = u; }
      }
    }
  }

  /** Parses and checks the twin; what is unusable goes to `skipped` with a reason. */
  function loadTwin() {
    const el = $('tagtwin-data');
    if (!el) throw new Error('index.html has no <script id="tagtwin-data">: it was not written by tagtwin twin');
    let twin;
    try {
      twin = JSON.parse(el.textContent);
    } catch (e) {
      throw new Error(`The twin data in index.html is not valid JSON (${e.message}). Write the twin again with tagtwin twin.`);
    }
    el.textContent = ''; // the string can be large; the parsed object is all we need
    if (!twin || typeof twin !== 'object') throw new Error('The twin data is not a JSON object.');
    const skipped = [];
    if (Array.isArray(twin.skipped)) {
      for (const s of twin.skipped) if (s) skipped.push({ what: String(s.what ?? '?'), reason: String(s.reason ?? '') });
    }
    if (twin.schema !== 'tagtwin-twin/1') {
      skipped.push({ what: 'schema', reason: `expected "tagtwin-twin/1", found ${JSON.stringify(twin.schema)}; showing what can be read` });
    }

    const tags = [];
    const seen = new Set();
    for (const t of Array.isArray(twin.tags) ? twin.tags : []) {
      const epc = t && typeof t.epc === 'string' ? t.epc : null;
      if (!epc) { skipped.push({ what: 'tag without EPC', reason: 'no "epc" in the twin data' }); continue; }
      if (!isVec3(t.position)) { skipped.push({ what: `tag ${epc}`, reason: 'no finite position in the twin data' }); continue; }
      if (seen.has(epc)) { skipped.push({ what: `tag ${epc}`, reason: 'duplicate EPC: the first one is shown' }); continue; }
      seen.add(epc);
      const sigma = isVec3(t.sigma) && t.sigma.every((x) => x >= 0) ? t.sigma : [0, 0, 0];
      const truth = isVec3(t.truth) ? t.truth : null;
      let errorM = typeof t.error_m === 'number' && Number.isFinite(t.error_m) ? t.error_m : null;
      if (errorM === null && truth) errorM = Math.hypot(t.position[0] - truth[0], t.position[1] - truth[1], t.position[2] - truth[2]);
      tags.push({
        epc,
        position: t.position,
        sigma,
        sigmaMag: Math.hypot(sigma[0], sigma[1], sigma[2]),
        nReads: Number.isFinite(t.n_reads) ? t.n_reads : null,
        method: t.method == null ? null : String(t.method),
        zone: t.zone == null || t.zone === '' ? null : String(t.zone),
        confidence: Number.isFinite(t.confidence) ? t.confidence : null,
        truth,
        errorM,
        note: t.note == null || t.note === '' ? null : String(t.note),
      });
    }

    const zones = [];
    for (const z of Array.isArray(twin.zones) ? twin.zones : []) {
      if (!z || typeof z.name !== 'string') { skipped.push({ what: 'zone without name', reason: 'no "name" in the twin data' }); continue; }
      if (!isVec3(z.center) || !isVec3(z.size)) { skipped.push({ what: `zone ${z.name}`, reason: 'no finite center/size: listed, not drawn' }); zones.push({ name: z.name, kind: z.kind ?? null, drawable: false }); continue; }
      zones.push({ name: z.name, kind: z.kind == null ? null : String(z.kind), center: z.center, size: z.size, yaw: Number.isFinite(z.yaw_rad) ? z.yaw_rad : 0, drawable: true });
    }

    let trajectory = null;
    if (twin.trajectory && Array.isArray(twin.trajectory.positions)) {
      const p = twin.trajectory.positions.filter(isVec3);
      const bad = twin.trajectory.positions.length - p.length;
      if (bad > 0) skipped.push({ what: `trajectory: ${bad} poses`, reason: 'not finite [x, y, z]' });
      if (p.length >= 2) trajectory = p;
    }

    let cloud = null;
    const c = twin.cloud;
    if (c && typeof c.positions === 'string') {
      try {
        const bytes = decodeBase64(c.positions);
        let n = Math.floor(bytes.byteLength / 12);
        if (Number.isFinite(c.count) && c.count !== n) {
          skipped.push({ what: 'cloud', reason: `count says ${fmtInt(c.count)} points, positions hold ${fmtInt(n)}: showing ${fmtInt(Math.min(n, c.count))}` });
          n = Math.min(n, c.count);
        }
        let positions = f32FromBytes(bytes, n * 3);
        if (positions.buffer === bytes.buffer && bytes.byteLength !== n * 12) positions = positions.slice();
        let colors = null;
        if (typeof c.colors === 'string') {
          const cb = decodeBase64(c.colors);
          if (cb.byteLength >= n * 3) colors = cb.byteLength === n * 3 ? cb : cb.subarray(0, n * 3);
          else skipped.push({ what: 'cloud colours', reason: `${fmtInt(cb.byteLength)} bytes for ${fmtInt(n)} points: drawn grey` });
        }
        if (colors && colors.buffer === bytes.buffer) colors = colors.slice();
        shufflePoints(positions, colors, n, rng(0x7a67));
        cloud = {
          count: n,
          positions,
          colors,
          voxelM: Number.isFinite(c.voxel_m) && c.voxel_m > 0 ? c.voxel_m : null,
          sourcePoints: Number.isFinite(c.source_points) ? c.source_points : null,
        };
      } catch (e) {
        skipped.push({ what: 'cloud', reason: `positions are not valid base64 (${e.message})` });
      }
    }

    return {
      title: typeof twin.title === 'string' && twin.title ? twin.title : 'tagtwin twin',
      generator: typeof twin.generator === 'string' ? twin.generator : null,
      schema: twin.schema,
      bounds: twin.bounds && isVec3(twin.bounds.min) && isVec3(twin.bounds.max) ? twin.bounds : null,
      cloud, trajectory, tags, zones, skipped,
    };
  }

  /**
   * A three.js polyhedron made indexed: shared vertices merged, smooth unit
   * normals. Software rasterizers shade each index once, so 10 000 instances
   * of a 12-vertex icosahedron cost 120 000 vertices, not 600 000.
   */
  function indexedSphere(polyhedron) {
    const src = polyhedron.getAttribute('position');
    const key = new Map(), pos = [], index = [];
    for (let i = 0; i < src.count; i++) {
      const x = src.getX(i), y = src.getY(i), z = src.getZ(i);
      const k = `${x.toFixed(5)},${y.toFixed(5)},${z.toFixed(5)}`;
      let j = key.get(k);
      if (j === undefined) { j = pos.length / 3; key.set(k, j); const l = Math.hypot(x, y, z); pos.push(x / l, y / l, z / l); }
      index.push(j);
    }
    polyhedron.dispose();
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
    g.setAttribute('normal', new THREE.Float32BufferAttribute(pos, 3));
    g.setIndex(index);
    g.computeBoundingSphere();
    return g;
  }

  /**
   * Keeps points at least `px` device pixels wide: a point narrower than a
   * pixel is only drawn where it covers a pixel centre, so a far, dense cloud
   * would look sparse.
   */
  function withMinPointSize(material, px) {
    material.onBeforeCompile = (shader) => {
      shader.vertexShader = shader.vertexShader.replace('#include <fog_vertex>', `#include <fog_vertex>\n\tgl_PointSize = max(gl_PointSize, ${px.toFixed(2)});`);
    };
    material.customProgramCacheKey = () => `min-point-size-${px}`;
    return material;
  }

  /**
   * Marker radius (m): a third of the median distance from a tag to its nearest
   * neighbour (on up to 2000 tags), within [diag / 1000, diag / 120] and
   * [1 cm, 25 cm]. Dense shelves get small markers, sparse scenes visible ones.
   */
  function markerRadiusFor(pos, diag) {
    const n = pos.length / 3;
    const lo = Math.max(diag / 1000, 0.01), hi = Math.max(Math.min(diag / 120, 0.25), lo);
    if (n < 2) return hi;
    const cell = diag / Math.max(4, Math.cbrt(n) * 2);
    const grid = new Map();
    const keyOf = (x, y, z) => `${Math.floor(x / cell)},${Math.floor(y / cell)},${Math.floor(z / cell)}`;
    for (let i = 0; i < n; i++) {
      const k = keyOf(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
      if (!grid.has(k)) grid.set(k, []);
      grid.get(k).push(i);
    }
    const step = Math.max(1, Math.floor(n / 2000));
    const nn = [];
    for (let i = 0; i < n; i += step) {
      const x = pos[3 * i], y = pos[3 * i + 1], z = pos[3 * i + 2];
      const cx = Math.floor(x / cell), cy = Math.floor(y / cell), cz = Math.floor(z / cell);
      let best = Infinity;
      for (let dx = -1; dx <= 1; dx++) for (let dy = -1; dy <= 1; dy++) for (let dz = -1; dz <= 1; dz++) {
        for (const j of grid.get(`${cx + dx},${cy + dy},${cz + dz}`) || []) {
          if (j === i) continue;
          const d = Math.hypot(pos[3 * j] - x, pos[3 * j + 1] - y, pos[3 * j + 2] - z);
          if (d > 1e-6 && d < best) best = d;
        }
      }
      if (best < Infinity) nn.push(best);
    }
    if (!nn.length) return hi;
    nn.sort((a, b) => a - b);
    return clamp(nn[nn.length >> 1] / 3, lo, hi);
  }

  /** Bounds to frame: the data's, else computed; at least half a metre each way. */
  function sceneBounds(tw) {
    const box = new THREE.Box3();
    if (tw.bounds) {
      box.min.fromArray(tw.bounds.min);
      box.max.fromArray(tw.bounds.max);
    }
    if (box.isEmpty()) {
      box.makeEmpty();
      const v = new THREE.Vector3();
      for (const t of tw.tags) box.expandByPoint(v.fromArray(t.position));
      if (tw.trajectory) for (const p of tw.trajectory) box.expandByPoint(v.fromArray(p));
      if (tw.cloud) {
        const p = tw.cloud.positions;
        for (let i = 0; i < p.length; i += 3) if (Number.isFinite(p[i] + p[i + 1] + p[i + 2])) box.expandByPoint(v.set(p[i], p[i + 1], p[i + 2]));
      }
      if (box.isEmpty()) box.set(new THREE.Vector3(-1, -1, 0), new THREE.Vector3(1, 1, 1));
    }
    const center = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3()).max(new THREE.Vector3(0.5, 0.5, 0.5));
    return new THREE.Box3().setFromCenterAndSize(center, size);
  }

  /** The WebGL renderer's name (e.g. "ANGLE (... SwiftShader ...)"), or null. */
  function webglRendererName() {
    try {
      const gl = document.createElement('canvas').getContext('webgl2') || document.createElement('canvas').getContext('webgl');
      if (!gl) return null;
      let name = gl.getParameter(gl.RENDERER);
      if (!name || /^WebKit WebGL$/i.test(name)) {
        const ext = gl.getExtension('WEBGL_debug_renderer_info');
        if (ext) name = gl.getParameter(ext.UNMASKED_RENDERER_WEBGL);
      }
      const lose = gl.getExtension('WEBGL_lose_context');
      if (lose) lose.loseContext();
      return String(name);
    } catch (e) {
      return null;
    }
  }

  // ---------------------------------------------------------------- viewer

  function main() {
    const t0 = performance.now();
    const tw = loadTwin();
    const t1 = performance.now();
    api.timings.parseMs = Math.round(t1 - t0);

    if (!window.THREE || !THREE.WebGLRenderer) throw new Error('three.js is missing from index.html.');
    if (!THREE.OrbitControls) throw new Error('OrbitControls is missing from index.html.');
    THREE.ColorManagement.enabled = false; // colours are shown as given (sRGB bytes)

    const tags = tw.tags;
    const nTags = tags.length;
    api.tagCount = nTags;
    document.title = document.title || tw.title;
    $('twin-title').textContent = tw.title;
    $('twin-title').title = tw.title;

    // Renderer, camera, controls.
    const host = $('canvas-host');
    const glName = webglRendererName();
    // A CPU rasterizer pays for multisampling on every pixel: there, edges stay aliased.
    const software = !!glName && /swiftshader|llvmpipe|softpipe|software|microsoft basic render/i.test(glName);
    api.webgl = { renderer: glName, software, antialias: !software };
    let renderer;
    try {
      renderer = new THREE.WebGLRenderer({ antialias: !software, powerPreference: 'high-performance' });
    } catch (e) {
      throw new Error(`WebGL is not available in this browser (${e.message || e}). Open index.html in a browser with WebGL enabled.`);
    }
    renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
    renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    renderer.setClearColor(COLORS.background, 1);
    host.appendChild(renderer.domElement);
    const canvas = renderer.domElement;
    canvas.tabIndex = 0;

    const bounds = sceneBounds(tw);
    const center = bounds.getCenter(new THREE.Vector3());
    const diag = bounds.getSize(new THREE.Vector3()).length();

    const scene = new THREE.Scene();
    const camera = new THREE.PerspectiveCamera(50, 1, Math.max(diag / 5000, 0.002), diag * 30);
    camera.up.set(0, 0, 1); // W is z-up; set before OrbitControls reads it
    scene.add(camera);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x404650, 2.2));
    const headLight = new THREE.DirectionalLight(0xffffff, 1.6);
    headLight.position.set(0.3, 0.6, 1);
    camera.add(headLight); // lights the side you look at
    camera.add(headLight.target);

    const controls = new THREE.OrbitControls(camera, canvas);
    controls.enableDamping = true;
    controls.dampingFactor = 0.18;
    controls.zoomToCursor = true;
    controls.minDistance = Math.max(diag / 2000, 0.02);
    controls.maxDistance = diag * 6;
    controls.screenSpacePanning = true;

    // Cloud.
    let cloudPoints = null;
    const pointSizeInput = $('point-size');
    if (tw.cloud && tw.cloud.count > 0) {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(tw.cloud.positions, 3));
      if (tw.cloud.colors) g.setAttribute('color', new THREE.BufferAttribute(tw.cloud.colors, 3, true));
      g.boundingSphere = new THREE.Sphere(center.clone(), diag); // not scanned: 1e6 points
      const m = withMinPointSize(new THREE.PointsMaterial({
        size: 0.02,
        sizeAttenuation: true,
        vertexColors: !!tw.cloud.colors,
        color: tw.cloud.colors ? 0xffffff : COLORS.cloudGrey,
      }), 1.5 * renderer.getPixelRatio());
      cloudPoints = new THREE.Points(g, m);
      cloudPoints.frustumCulled = false;
      cloudPoints.renderOrder = 0;
      scene.add(cloudPoints);
      const defaultCm = tw.cloud.voxelM ? clamp(tw.cloud.voxelM * 100 * 1.25, 0.5, 8) : 2;
      pointSizeInput.value = String(Math.round(defaultCm * 2) / 2);
    } else {
      pointSizeInput.disabled = true;
      $('t-cloud').disabled = true;
      $('t-cloud').checked = false;
    }
    const applyPointSize = () => {
      const cm = parseFloat(pointSizeInput.value);
      $('point-size-v').textContent = cloudPoints ? `${cm} cm` : 'no cloud';
      if (cloudPoints) cloudPoints.material.size = cm / 100;
    };
    applyPointSize();

    // Tags: colour scale on |sigma|.
    const sigmaMags = tags.map((t) => t.sigmaMag).sort((a, b) => a - b);
    const q95 = sigmaMags.length ? sigmaMags[Math.min(sigmaMags.length - 1, Math.floor(0.95 * sigmaMags.length))] : 0;
    const scaleMax = niceCeil(q95 > 0 ? q95 : sigmaMags.length ? sigmaMags[sigmaMags.length - 1] : 0);
    const tagRgb = tags.map((t) => rampRgb(t.sigmaMag / scaleMax));

    const tagPos = new Float32Array(nTags * 3);
    tags.forEach((t, i) => tagPos.set(t.position, 3 * i));
    const baseRadius = markerRadiusFor(tagPos, diag);

    const markerMat = new THREE.MeshLambertMaterial({ color: 0xffffff });
    const markerGeom = indexedSphere(new THREE.IcosahedronGeometry(1, 0)); // 12 vertices
    const markers = new THREE.InstancedMesh(markerGeom, markerMat, Math.max(nTags, 1));
    markers.count = nTags;
    markers.renderOrder = 2;
    const ellMat = new THREE.MeshLambertMaterial({ color: 0xffffff, transparent: true, opacity: 0.3, depthWrite: false });
    const ellipsoids = new THREE.InstancedMesh(indexedSphere(new THREE.IcosahedronGeometry(1, 1)), ellMat, Math.max(nTags, 1));
    ellipsoids.count = nTags;
    ellipsoids.renderOrder = 3;
    // Ellipsoid instance k is tag randomOrder[k] (so is error line k, of those with truth): for the level of detail.
    const randomOrder = Array.from({ length: nTags }, (_, i) => i);
    {
      const rand = rng(0x51a9);
      for (let k = nTags - 1; k > 0; k--) { const j = Math.floor(rand() * (k + 1)); [randomOrder[k], randomOrder[j]] = [randomOrder[j], randomOrder[k]]; }
    }
    {
      const ellOrder = randomOrder;
      const m = new THREE.Matrix4(), q = new THREE.Quaternion(), p = new THREE.Vector3(), s = new THREE.Vector3(), c = new THREE.Color();
      for (let i = 0; i < nTags; i++) {
        c.setRGB(tagRgb[i][0], tagRgb[i][1], tagRgb[i][2]);
        markers.setColorAt(i, c);
        const t = tags[ellOrder[i]], e = tagRgb[ellOrder[i]];
        p.fromArray(t.position);
        ellipsoids.setMatrixAt(i, m.compose(p, q, s.set(Math.max(t.sigma[0], 1e-6), Math.max(t.sigma[1], 1e-6), Math.max(t.sigma[2], 1e-6))));
        ellipsoids.setColorAt(i, c.setRGB(e[0], e[1], e[2]));
      }
      if (nTags === 0) { markers.setColorAt(0, c.set(0xffffff)); ellipsoids.setColorAt(0, c); }
      ellipsoids.computeBoundingSphere();
    }
    let markerRadius = baseRadius;
    const tagSizeInput = $('tag-size');
    const applyTagSize = () => {
      const k = parseFloat(tagSizeInput.value);
      markerRadius = baseRadius * k;
      $('tag-size-v').textContent = fmtLen(markerRadius);
      const m = new THREE.Matrix4(), p = new THREE.Vector3(), s = new THREE.Vector3(markerRadius, markerRadius, markerRadius), q = new THREE.Quaternion();
      for (let i = 0; i < nTags; i++) markers.setMatrixAt(i, m.compose(p.fromArray(tagPos, 3 * i), q, s));
      markers.instanceMatrix.needsUpdate = true;
      markers.computeBoundingSphere();
    };
    applyTagSize();
    scene.add(markers);
    // While the camera moves on a slow (software) renderer, the markers are drawn as square points instead.
    const markerPoints = (() => {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(tagPos, 3));
      const col = new Float32Array(nTags * 3);
      tagRgb.forEach((c, i) => col.set(c, 3 * i));
      g.setAttribute('color', new THREE.BufferAttribute(col, 3));
      const pts = new THREE.Points(g, withMinPointSize(new THREE.PointsMaterial({ vertexColors: true, sizeAttenuation: true }), 2 * renderer.getPixelRatio()));
      pts.frustumCulled = false;
      pts.visible = false;
      pts.renderOrder = 2;
      return pts;
    })();
    scene.add(markerPoints);
    let tagsOn = true;
    scene.add(ellipsoids);

    // Truth-vs-estimate error lines and the truth points.
    let errorLines = null, truthPoints = null, truthCount = 0;
    {
      const withTruth = randomOrder.map((i) => tags[i]).filter((t) => t.truth);
      if (withTruth.length) {
        const lp = new Float32Array(withTruth.length * 6), tp = new Float32Array(withTruth.length * 3);
        withTruth.forEach((t, i) => { lp.set(t.position, 6 * i); lp.set(t.truth, 6 * i + 3); tp.set(t.truth, 3 * i); });
        const lg = new THREE.BufferGeometry();
        lg.setAttribute('position', new THREE.BufferAttribute(lp, 3));
        truthCount = withTruth.length;
        errorLines = new THREE.LineSegments(lg, new THREE.LineBasicMaterial({ color: COLORS.error, transparent: true, opacity: 0.9 }));
        errorLines.renderOrder = 4;
        const tg = new THREE.BufferGeometry();
        tg.setAttribute('position', new THREE.BufferAttribute(tp, 3));
        truthPoints = new THREE.Points(tg, new THREE.PointsMaterial({ color: COLORS.error, size: 4, sizeAttenuation: false }));
        truthPoints.renderOrder = 4;
        scene.add(errorLines, truthPoints);
        // Thousands of error lines hide the tags: then they start hidden (the toggle brings them).
        if (truthCount > 2000) $('t-errors').checked = false;
      } else {
        $('t-errors').disabled = true;
        $('t-errors').checked = false;
      }
    }

    // Trajectory.
    let trajectoryLine = null;
    if (tw.trajectory) {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(tw.trajectory.flat()), 3));
      trajectoryLine = new THREE.Line(g, new THREE.LineBasicMaterial({ color: COLORS.trajectory }));
      trajectoryLine.renderOrder = 1;
      scene.add(trajectoryLine);
    } else {
      $('t-trajectory').disabled = true;
      $('t-trajectory').checked = false;
    }

    // Zones: boxes (one LineSegments) and labels.
    const zoneByName = new Map(tw.zones.map((z) => [z.name, z]));
    let zoneLines = null;
    const zoneLabels = [];
    const drawable = tw.zones.filter((z) => z.drawable);
    if (drawable.length) {
      const pts = new Float32Array(drawable.length * 24 * 3);
      const EDGES = [[0, 1], [1, 3], [3, 2], [2, 0], [4, 5], [5, 7], [7, 6], [6, 4], [0, 4], [1, 5], [2, 6], [3, 7]];
      let o = 0;
      for (const z of drawable) {
        const [cx, cy, cz] = z.center, [sx, sy, sz] = z.size, cs = Math.cos(z.yaw), sn = Math.sin(z.yaw);
        const corner = (k) => {
          const lx = (k & 1 ? 0.5 : -0.5) * sx, ly = (k & 2 ? 0.5 : -0.5) * sy, lz = (k & 4 ? 0.5 : -0.5) * sz;
          return [cx + cs * lx - sn * ly, cy + sn * lx + cs * ly, cz + lz];
        };
        for (const [a, b] of EDGES) { pts.set(corner(a), o); pts.set(corner(b), o + 3); o += 6; }
      }
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(pts, 3));
      zoneLines = new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: COLORS.zone, transparent: true, opacity: 0.5 }));
      zoneLines.renderOrder = 1;
      scene.add(zoneLines);
      const labelHost = $('labels');
      for (const z of drawable.slice(0, 300)) {
        const el = document.createElement('div');
        el.className = 'zone-label';
        el.textContent = z.name;
        labelHost.appendChild(el);
        zoneLabels.push({ el, pos: new THREE.Vector3(z.center[0], z.center[1], z.center[2] + z.size[2] / 2), shown: true });
      }
    } else {
      $('t-zones').disabled = true;
      $('t-zones').checked = false;
    }

    // Search matches and the selection: screen-size rings drawn over everything.
    const ringTexture = (() => {
      const c = document.createElement('canvas');
      c.width = c.height = 64;
      const g = c.getContext('2d');
      g.strokeStyle = '#fff';
      g.lineWidth = 7;
      g.beginPath();
      g.arc(32, 32, 26, 0, 2 * Math.PI);
      g.stroke();
      const t = new THREE.CanvasTexture(c);
      return t;
    })();
    const ringMaterial = (color, size) => new THREE.PointsMaterial({
      color, size, map: ringTexture, sizeAttenuation: false, transparent: true, depthTest: false, depthWrite: false, alphaTest: 0.05,
    });
    const matchPoints = new THREE.Points(new THREE.BufferGeometry(), ringMaterial(COLORS.match, 16));
    matchPoints.geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3), 3));
    matchPoints.geometry.setDrawRange(0, 0);
    matchPoints.frustumCulled = false;
    matchPoints.renderOrder = 10;
    const selPoint = new THREE.Points(new THREE.BufferGeometry(), ringMaterial(COLORS.selected, 26));
    selPoint.geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3), 3));
    selPoint.frustumCulled = false;
    selPoint.visible = false;
    selPoint.renderOrder = 11;
    scene.add(matchPoints, selPoint);

    const t2 = performance.now();
    api.timings.sceneMs = Math.round(t2 - t1);

    // ------------------------------------------------------------ render loop
    let rafPending = false;
    let continuous = 0; // > 0 while frameStats measures
    let frameHook = null;
    let tween = null;
    let dragging = false;
    let firstDone = false;
    const gl = renderer.getContext();
    const cloudCount = cloudPoints ? tw.cloud.count : 0;
    /** Level of detail while moving: the drawn fraction of cloud and ellipsoids, adapted to the frame time. */
    const lod = { scale: 1, full: true, lastMoving: 0, refineTimer: 0, fullFrameMs: null };
    const LOD_TARGET_MS = 25; // GPU time of a moving frame: two display refreshes at 60 Hz, with slack

    function requestRender() {
      if (!rafPending) {
        rafPending = true;
        requestAnimationFrame(onFrame);
      }
    }

    function setDetail(full) {
      lod.full = full;
      const f = full ? 1 : lod.scale;
      if (cloudPoints) cloudPoints.geometry.setDrawRange(0, full ? Infinity : Math.max(Math.min(2000, cloudCount), Math.floor(cloudCount * f)));
      ellipsoids.count = full ? nTags : Math.floor(nTags * f);
      if (errorLines) {
        const n = full ? Infinity : Math.floor(truthCount * f);
        errorLines.geometry.setDrawRange(0, 2 * n);
        truthPoints.geometry.setDrawRange(0, n);
      }
      const proxy = !full && nTags > 2000; // a few spheres cost nothing: keep them
      markers.visible = tagsOn && !proxy;
      markerPoints.visible = tagsOn && proxy;
      // Points are sized like the spheres: three scales size by (canvas height / 2) / depth.
      markerPoints.material.size = 2 * markerRadius / Math.tan(THREE.MathUtils.degToRad(camera.fov) / 2);
    }

    /** Resolves, with the ms elapsed since `t`, once the GPU has done all commands issued so far. */
    function gpuDone(t) {
      return new Promise((resolve) => {
        if (typeof WebGL2RenderingContext === 'undefined' || !(gl instanceof WebGL2RenderingContext)) {
          requestAnimationFrame(() => requestAnimationFrame(() => resolve(performance.now() - t)));
          return;
        }
        const sync = gl.fenceSync(gl.SYNC_GPU_COMMANDS_COMPLETE, 0);
        gl.flush();
        const poll = () => {
          if (gl.getSyncParameter(sync, gl.SYNC_STATUS) === gl.SIGNALED) {
            gl.deleteSync(sync);
            resolve(performance.now() - t);
          } else setTimeout(poll, 2);
        };
        setTimeout(poll, 0);
      });
    }

    /** Renders everything; resolves with the time that took, GPU included, in ms. */
    function renderFull() {
      setDetail(true);
      const t = performance.now();
      renderer.render(scene, camera);
      return gpuDone(t).then((ms) => { lod.fullFrameMs = ms; return ms; });
    }

    const labelV = new THREE.Vector3();
    /** Places the zone labels; nearest first, a label that would overlap a placed one is hidden. */
    function updateLabels() {
      const show = zoneLines && zoneLines.visible;
      const w = host.clientWidth, h = host.clientHeight;
      const placed = [];
      for (const l of zoneLabels) {
        l.depth = Infinity;
        if (!show) continue;
        labelV.copy(l.pos).applyMatrix4(camera.matrixWorldInverse);
        if (labelV.z >= -camera.near) continue;
        l.depth = -labelV.z;
        labelV.applyMatrix4(camera.projectionMatrix);
        l.x = (labelV.x + 1) / 2 * w;
        l.y = (1 - labelV.y) / 2 * h;
      }
      const order = zoneLabels.filter((l) => l.depth < Infinity).sort((a, b) => a.depth - b.depth);
      const visibleSet = new Set();
      for (const l of order) {
        if (l.x < -50 || l.x > w + 50 || l.y < -20 || l.y > h + 20) continue;
        if (!l.w) { l.w = l.el.offsetWidth || 8 * l.el.textContent.length; l.h = l.el.offsetHeight || 16; }
        const r = { x0: l.x - l.w / 2 - 2, x1: l.x + l.w / 2 + 2, y0: l.y - l.h - 1, y1: l.y + 1 };
        if (placed.some((p) => r.x0 < p.x1 && r.x1 > p.x0 && r.y0 < p.y1 && r.y1 > p.y0)) continue;
        placed.push(r);
        visibleSet.add(l);
        l.el.style.left = `${l.x.toFixed(1)}px`;
        l.el.style.top = `${l.y.toFixed(1)}px`;
      }
      for (const l of zoneLabels) {
        const visible = visibleSet.has(l);
        if (visible !== l.shown) { l.el.style.display = visible ? '' : 'none'; l.shown = visible; }
      }
    }

    /** The fence of the last frame drawn while moving: frames are paced to the GPU, and timed. */
    let inflight = null;
    const hasFences = typeof WebGL2RenderingContext !== 'undefined' && gl instanceof WebGL2RenderingContext;

    function adapt(frameMs) {
      lod.scale = clamp(lod.scale * clamp(LOD_TARGET_MS / Math.max(frameMs, 1), 0.1, 1.25), 0.0005, 1);
    }

    function onFrame(now) {
      rafPending = false;
      if (!firstDone) { firstDone = true; firstFrame(); return; }
      if (tween) {
        const f = clamp((now - tween.start) / tween.ms, 0, 1), e = f * f * (3 - 2 * f);
        camera.position.lerpVectors(tween.fromPos, tween.toPos, e);
        controls.target.lerpVectors(tween.fromTarget, tween.toTarget, e);
        if (f >= 1) tween = null;
      }
      const changed = controls.update();
      const moving = changed || dragging || !!tween || continuous > 0;
      if (inflight) {
        if (inflight.doneAt) {
          adapt(inflight.doneAt - inflight.t);
          inflight = null;
        } else if (moving) {
          requestRender(); // the GPU is still on the last frame: draw the newest view once it is done
          return;
        } else {
          inflight.abandoned = true;
          inflight = null;
        }
      }
      if (moving) {
        if (!hasFences && lod.lastMoving) adapt(now - lod.lastMoving);
        lod.lastMoving = now;
        setDetail(lod.scale >= 1);
        clearTimeout(lod.refineTimer);
        lod.refineTimer = 0;
      } else {
        lod.lastMoving = 0;
        setDetail(true);
      }
      const r0 = performance.now();
      renderer.render(scene, camera);
      const r1 = performance.now();
      if (moving && hasFences) {
        const f = { sync: gl.fenceSync(gl.SYNC_GPU_COMMANDS_COMPLETE, 0), t: r0, doneAt: 0, abandoned: false };
        gl.flush();
        const poll = () => {
          if (gl.getSyncParameter(f.sync, gl.SYNC_STATUS) === gl.SIGNALED) {
            f.doneAt = performance.now();
            gl.deleteSync(f.sync);
          } else setTimeout(poll, 1);
        };
        setTimeout(poll, 1);
        inflight = f;
      }
      updateLabels();
      if (frameHook) frameHook(now, r1 - r0, lod.full ? cloudCount : cloudPoints ? Math.min(cloudCount, cloudPoints.geometry.drawRange.count) : 0);
      if (changed || tween || continuous > 0) requestRender();
      else if (moving && !lod.full && !lod.refineTimer) {
        // At rest after moving: draw everything once the camera stayed still a moment.
        lod.refineTimer = setTimeout(() => { lod.refineTimer = 0; if (!dragging) requestRender(); }, 200);
      }
    }

    controls.addEventListener('start', () => { dragging = true; });
    controls.addEventListener('end', () => { dragging = false; requestRender(); });
    controls.addEventListener('change', requestRender);

    let sizeW = 0, sizeH = 0;
    function resize() {
      const w = Math.max(host.clientWidth, 1), h = Math.max(host.clientHeight, 1);
      if (w === sizeW && h === sizeH) return;
      sizeW = w;
      sizeH = h;
      renderer.setSize(w, h, false);
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
      requestRender();
    }
    new ResizeObserver(resize).observe(host);

    // ------------------------------------------------------------ views
    const viewDir = new THREE.Vector3(-0.55, -0.95, 0.75).normalize(); // from front-left, above

    /** Distance along `dir` (unit, target to camera) from the box centre at which all 8 corners are in view. */
    function fitDistance(box, dir) {
      const tv = Math.tan(THREE.MathUtils.degToRad(camera.fov) / 2) * 0.9, th = tv * camera.aspect;
      const right = new THREE.Vector3().crossVectors(camera.up, dir).normalize();
      if (right.lengthSq() < 0.5) right.set(1, 0, 0);
      const up = new THREE.Vector3().crossVectors(dir, right);
      const c = box.getCenter(new THREE.Vector3()), o = new THREE.Vector3();
      let d = 0;
      for (let k = 0; k < 8; k++) {
        o.set(k & 1 ? box.max.x : box.min.x, k & 2 ? box.max.y : box.min.y, k & 4 ? box.max.z : box.min.z).sub(c);
        const along = o.dot(dir); // towards the camera
        d = Math.max(d, Math.abs(o.dot(right)) / th + along, Math.abs(o.dot(up)) / tv + along);
      }
      return d;
    }

    function moveCamera(toTarget, toPos, animate) {
      if (!animate) {
        tween = null;
        // Drop what damping still has to apply (an update without damping zeroes it).
        controls.enableDamping = false;
        controls.update();
        controls.enableDamping = true;
        controls.target.copy(toTarget);
        camera.position.copy(toPos);
        controls.update();
      } else {
        tween = { start: performance.now(), ms: 350, fromPos: camera.position.clone(), fromTarget: controls.target.clone(), toPos: toPos.clone(), toTarget: toTarget.clone() };
      }
      requestRender();
    }

    function frameBox(box, animate) {
      const c = box.getCenter(new THREE.Vector3());
      const d = Math.max(fitDistance(box, viewDir), 0.5);
      moveCamera(c, c.clone().addScaledVector(viewDir, d), animate);
    }

    const resetView = (animate) => frameBox(bounds, animate);

    function frameTag(i, animate = true) {
      const p = new THREE.Vector3().fromArray(tagPos, 3 * i);
      const dir = camera.position.clone().sub(controls.target);
      const cur = dir.length();
      if (cur < 1e-9) dir.copy(viewDir); else dir.divideScalar(cur);
      const want = Math.max(2.5, 10 * tags[i].sigmaMag, 40 * markerRadius);
      const d = Math.min(Math.max(cur, controls.minDistance), Math.max(want, controls.minDistance));
      moveCamera(p, p.clone().addScaledVector(dir, d), animate);
    }

    // ------------------------------------------------------------ selection
    const epcIndex = new Map(tags.map((t, i) => [t.epc, i]));
    const epcLower = tags.map((t) => t.epc.toLowerCase());
    let selectedIdx = null;
    const panel = $('tag-panel');
    const panelIdle = panel.innerHTML;

    function renderPanel() {
      if (selectedIdx === null) { panel.innerHTML = panelIdle; return; }
      const t = tags[selectedIdx];
      const xyz = (v) => `${fmtM(v[0])}, ${fmtM(v[1])}, ${fmtM(v[2])} m`;
      const z = t.zone ? zoneByName.get(t.zone) : null;
      const rows = [
        ['position', `<span class="mono">${xyz(t.position)}</span>`],
        ['sigma', t.sigmaMag > 0 ? `<span class="mono">${xyz(t.sigma)}</span><br><span class="muted">|&sigma;| ${fmtM(t.sigmaMag)} m</span>` : '<span class="muted">0 (not given)</span>'],
        ['reads', t.nReads === null ? '<span class="muted">unknown</span>' : escapeHtml(fmtInt(t.nReads))],
        ['method', t.method ? escapeHtml(t.method) : '<span class="muted">unknown</span>'],
        ['zone', t.zone ? escapeHtml(t.zone) + (z && z.kind ? ` <span class="muted">(${escapeHtml(z.kind)})</span>` : '') : '<span class="muted">no zone</span>'],
        ['confidence', t.confidence === null ? '<span class="muted">unknown</span>' : t.confidence.toFixed(3)],
        ['truth error', t.errorM === null ? '<span class="muted">no truth</span>' : `${fmtM(t.errorM)} m`],
      ];
      if (t.truth) rows.push(['truth', `<span class="mono">${xyz(t.truth)}</span>`]);
      panel.innerHTML =
        `<div class="head"><span class="dot" style="background:${rgbCss(tagRgb[selectedIdx])}"></span>` +
        `<span class="epc mono">${escapeHtml(t.epc)}</span><button type="button" class="close" title="Close (Esc)" aria-label="Close">&times;</button></div>` +
        `<table>${rows.map(([k, v]) => `<tr><th>${k}</th><td>${v}</td></tr>`).join('')}</table>` +
        (t.note ? `<div class="note">${escapeHtml(t.note)}</div>` : '');
    }
    panel.addEventListener('click', (e) => { if (e.target.closest('.close')) selectIndex(null); });

    function selectIndex(i, opts = {}) {
      selectedIdx = i;
      if (i === null) {
        selPoint.visible = false;
      } else {
        selPoint.geometry.attributes.position.array.set(tags[i].position);
        selPoint.geometry.attributes.position.needsUpdate = true;
        selPoint.visible = true;
        if (opts.frame) frameTag(i);
      }
      $('frame-selected').disabled = i === null;
      renderPanel();
      list.showSelected(i, opts.scroll !== false);
      requestRender();
    }

    // ------------------------------------------------------------ picking
    const raycaster = new THREE.Raycaster();
    const ndc = new THREE.Vector2();
    const projV = new THREE.Vector3();

    /** Tag index under the page point (CSS px), or null: the marker the ray hits first, else the nearest within 8 px. */
    function pickIndex(clientX, clientY) {
      if (!tagsOn || nTags === 0) return null;
      const rect = canvas.getBoundingClientRect();
      ndc.set((clientX - rect.left) / rect.width * 2 - 1, -((clientY - rect.top) / rect.height) * 2 + 1);
      raycaster.setFromCamera(ndc, camera);
      const hits = raycaster.intersectObject(markers, false);
      if (hits.length) return hits[0].instanceId;
      let best = null, bestD2 = 64;
      const m = new THREE.Matrix4().multiplyMatrices(camera.projectionMatrix, camera.matrixWorldInverse);
      const e = m.elements;
      for (let i = 0; i < nTags; i++) {
        const x = tagPos[3 * i], y = tagPos[3 * i + 1], z = tagPos[3 * i + 2];
        const w = e[3] * x + e[7] * y + e[11] * z + e[15];
        if (w <= camera.near) continue;
        const sx = ((e[0] * x + e[4] * y + e[8] * z + e[12]) / w + 1) / 2 * rect.width + rect.left;
        const sy = (1 - (e[1] * x + e[5] * y + e[9] * z + e[13]) / w) / 2 * rect.height + rect.top;
        const d2 = (sx - clientX) ** 2 + (sy - clientY) ** 2;
        if (d2 < bestD2) { bestD2 = d2; best = i; }
      }
      return best;
    }

    let down = null;
    canvas.addEventListener('pointerdown', (e) => { down = e.button === 0 ? { x: e.clientX, y: e.clientY, id: e.pointerId } : null; });
    canvas.addEventListener('pointerup', (e) => {
      if (!down || e.pointerId !== down.id) return;
      const moved = Math.hypot(e.clientX - down.x, e.clientY - down.y);
      down = null;
      if (moved > 5) return;
      const i = pickIndex(e.clientX, e.clientY);
      if (i !== null) selectIndex(i, { frame: false });
    });

    // Hover: EPC tooltip, at most once per frame.
    const tip = document.createElement('div');
    tip.className = 'zone-label';
    tip.style.cssText = 'display:none;color:#fff;transform:translate(12px,-50%);z-index:2';
    $('labels').appendChild(tip);
    let hoverPending = null;
    canvas.addEventListener('pointermove', (e) => {
      if (e.buttons) { tip.style.display = 'none'; return; }
      if (hoverPending) { hoverPending = e; return; }
      hoverPending = e;
      requestAnimationFrame(() => {
        const ev = hoverPending;
        hoverPending = null;
        const i = pickIndex(ev.clientX, ev.clientY);
        canvas.style.cursor = i === null ? '' : 'pointer';
        if (i === null) { tip.style.display = 'none'; return; }
        const rect = canvas.getBoundingClientRect();
        tip.textContent = `${tags[i].epc}  |\u03c3| ${fmtLen(tags[i].sigmaMag)}`;
        const x = ev.clientX - rect.left;
        tip.style.left = `${x}px`;
        tip.style.top = `${ev.clientY - rect.top}px`;
        tip.style.transform = x > rect.width - 260 ? 'translate(calc(-100% - 12px), -50%)' : 'translate(12px, -50%)';
        tip.style.display = '';
      });
    });
    canvas.addEventListener('pointerleave', () => { tip.style.display = 'none'; });

    // ------------------------------------------------------------ tag list
    const list = buildList();

    function buildList() {
      const ROWS = 100;
      const groups = new Map();
      for (const z of tw.zones) groups.set(z.name, { name: z.name, kind: z.kind, zone: z, all: [] });
      tags.forEach((t, i) => {
        const key = t.zone === null ? null : t.zone;
        if (!groups.has(key)) groups.set(key, { name: key, kind: null, zone: zoneByName.get(key) || null, all: [] });
        groups.get(key).all.push(i);
      });
      const order = [...groups.values()].sort((a, b) => (a.name === null) - (b.name === null) || String(a.name).localeCompare(String(b.name), 'en', { numeric: true }));
      const host = $('tag-list');
      const groupOf = new Int32Array(nTags);
      for (const [gi, g] of order.entries()) {
        g.all.sort((a, b) => (tags[a].epc < tags[b].epc ? -1 : 1));
        g.all.forEach((i) => { groupOf[i] = gi; });
        g.items = g.all;
        g.shown = ROWS;
        g.open = false;
        g.el = document.createElement('div');
        g.el.className = 'group';
        g.el.dataset.g = String(gi);
        const frameBtn = g.zone && g.zone.drawable ? '<button type="button" class="link small frame" title="Frame this zone">frame</button>' : '';
        g.el.innerHTML =
          `<div class="group-head" role="treeitem"><span class="caret">&#9656;</span><span class="name">${g.name === null ? '<i>no zone</i>' : escapeHtml(g.name)}</span>` +
          `${g.kind ? `<span class="kind">${escapeHtml(g.kind)}</span>` : ''}${frameBtn}<span class="count"></span></div><div class="group-body"></div>`;
        g.head = g.el.firstChild;
        g.countEl = g.head.querySelector('.count');
        g.body = g.el.lastChild;
        host.appendChild(g.el);
      }
      let filter = null; // Set of matching indices, or null
      let activeRow = null;

      function rowHtml(i) {
        const t = tags[i];
        const cls = filter && filter.has(i) ? 'row match' : 'row';
        return `<div class="${cls}${i === selectedIdx ? ' active' : ''}" data-i="${i}"><span class="dot" style="background:${rgbCss(tagRgb[i])}"></span>` +
          `<span class="epc">${escapeHtml(t.epc)}</span><span class="sig">${fmtLen(t.sigmaMag)}</span></div>`;
      }

      function renderBody(g) {
        if (!g.open) { g.body.innerHTML = ''; return; }
        const n = Math.min(g.items.length, g.shown);
        let html = '';
        for (let k = 0; k < n; k++) html += rowHtml(g.items[k]);
        if (g.items.length > n) html += `<div class="more"><button type="button" class="link small" data-more="1">show ${Math.min(ROWS, g.items.length - n)} more (${fmtInt(g.items.length - n)} not shown)</button></div>`;
        if (g.items.length === 0) html = '<div class="empty muted small">no tags</div>';
        g.body.innerHTML = html;
        activeRow = selectedIdx === null ? activeRow : g.body.querySelector('.row.active') || activeRow;
      }

      function updateHead(g) {
        g.countEl.textContent = filter ? `${fmtInt(g.items.length)} / ${fmtInt(g.all.length)}` : fmtInt(g.all.length);
        g.el.style.display = filter && g.items.length === 0 ? 'none' : '';
      }

      function setOpen(g, open) {
        g.open = open;
        g.el.classList.toggle('open', open);
        renderBody(g);
      }

      order.forEach(updateHead);
      $('list-count').textContent = `${fmtInt(nTags)} tag${nTags === 1 ? '' : 's'} in ${fmtInt(order.length)} group${order.length === 1 ? '' : 's'}; click a group to open it`;
      if (order.length === 1) setOpen(order[0], true);

      host.addEventListener('click', (e) => {
        const gEl = e.target.closest('.group');
        if (!gEl) return;
        const g = order[+gEl.dataset.g];
        if (e.target.closest('.frame')) {
          const z = g.zone;
          const c = new THREE.Vector3().fromArray(z.center), s = new THREE.Vector3().fromArray(z.size);
          frameBox(new THREE.Box3().setFromCenterAndSize(c, s), true);
          return;
        }
        if (e.target.closest('.group-head')) { setOpen(g, !g.open); return; }
        if (e.target.closest('[data-more]')) { g.shown += ROWS; renderBody(g); return; }
        const row = e.target.closest('.row');
        if (row) selectIndex(+row.dataset.i, { frame: true, scroll: false });
      });
      $('collapse-all').addEventListener('click', () => order.forEach((g) => g.open && setOpen(g, false)));

      return {
        setFilter(matches) {
          filter = matches ? new Set(matches) : null;
          for (const g of order) {
            g.items = filter ? g.all.filter((i) => filter.has(i)) : g.all;
            g.shown = ROWS;
            updateHead(g);
            if (filter && matches.length <= 300 && g.items.length) setOpen(g, true);
            else renderBody(g);
          }
        },
        showSelected(i, scroll) {
          if (activeRow) activeRow.classList.remove('active');
          activeRow = null;
          if (i === null) return;
          const g = order[groupOf[i]];
          let k = g.items.indexOf(i);
          if (k < 0) return; // filtered out by the search
          if (k >= g.shown) g.shown = k + 1;
          if (!g.open) setOpen(g, true); else if (!g.body.querySelector(`[data-i="${i}"]`)) renderBody(g);
          activeRow = g.body.querySelector(`[data-i="${i}"]`);
          if (activeRow) {
            activeRow.classList.add('active');
            if (scroll) activeRow.scrollIntoView({ block: 'nearest' });
          }
        },
      };
    }

    // ------------------------------------------------------------ search
    let matches = [];
    let matchCursor = 0;
    const searchInput = $('search');

    function applySearch(q) {
      q = q.trim().toLowerCase();
      if (!q) {
        matches = [];
        $('search-status').textContent = '';
        matchPoints.geometry.setDrawRange(0, 0);
        list.setFilter(null);
        list.showSelected(selectedIdx, false);
        requestRender();
        return 0;
      }
      matches = [];
      for (let i = 0; i < nTags; i++) if (epcLower[i].includes(q)) matches.push(i);
      const arr = new Float32Array(Math.max(matches.length, 1) * 3);
      matches.forEach((i, k) => arr.set(tags[i].position, 3 * k));
      matchPoints.geometry.setAttribute('position', new THREE.BufferAttribute(arr, 3));
      matchPoints.geometry.setDrawRange(0, matches.length);
      list.setFilter(matches);
      matchCursor = 0;
      $('search-status').textContent = matches.length === 0 ? 'no tag matches' : matches.length === 1 ? '1 match' : `${fmtInt(matches.length)} matches (Enter: next)`;
      if (matches.length) selectIndex(matches[0], { frame: true });
      requestRender();
      return matches.length;
    }

    let searchTimer = null;
    searchInput.addEventListener('input', () => {
      clearTimeout(searchTimer);
      searchTimer = setTimeout(() => applySearch(searchInput.value), 120);
    });
    searchInput.addEventListener('keydown', (e) => {
      if (e.key === 'Enter') {
        clearTimeout(searchTimer);
        if (!matches.length) { applySearch(searchInput.value); return; }
        matchCursor = (matchCursor + (e.shiftKey ? matches.length - 1 : 1)) % matches.length;
        selectIndex(matches[matchCursor], { frame: true });
        $('search-status').textContent = `${matchCursor + 1} of ${fmtInt(matches.length)} matches`;
      } else if (e.key === 'Escape') {
        searchInput.value = '';
        applySearch('');
      }
    });

    // ------------------------------------------------------------ layers, toolbar, keys
    const layerToggles = [
      ['t-cloud', () => [cloudPoints]],
      ['t-tags', () => []],
      ['t-ellipsoids', () => [ellipsoids]],
      ['t-errors', () => [errorLines, truthPoints]],
      ['t-trajectory', () => [trajectoryLine]],
      ['t-zones', () => [zoneLines]],
    ];
    for (const [id, objs] of layerToggles) {
      const input = $(id);
      const apply = () => {
        for (const o of objs()) if (o) o.visible = input.checked;
        if (id === 't-tags') { tagsOn = input.checked; setDetail(lod.full); }
        requestRender();
      };
      input.addEventListener('change', apply);
      apply();
    }
    pointSizeInput.addEventListener('input', () => { applyPointSize(); requestRender(); });
    tagSizeInput.addEventListener('input', () => { applyTagSize(); requestRender(); });
    $('reset-view').addEventListener('click', () => resetView(true));
    $('frame-selected').addEventListener('click', () => selectedIdx !== null && frameTag(selectedIdx));
    window.addEventListener('keydown', (e) => {
      if (e.target instanceof HTMLInputElement && e.target.type !== 'checkbox' && e.target.type !== 'range') return;
      if (e.ctrlKey || e.metaKey || e.altKey) return;
      if (e.key === 'r' || e.key === 'R') resetView(true);
      else if ((e.key === 'f' || e.key === 'F') && selectedIdx !== null) frameTag(selectedIdx);
      else if (e.key === '/') { e.preventDefault(); searchInput.focus(); }
      else if (e.key === 'Escape') selectIndex(null);
    });

    // ------------------------------------------------------------ legend, summary, skipped
    {
      // scaleMax is 1, 2, 2.5 or 5 times a power of ten: 4 or 5 intervals end on it.
      const mant = scaleMax / Math.pow(10, Math.floor(Math.log10(scaleMax)) );
      const step = scaleMax / (Math.abs(mant - 2) < 1e-6 ? 4 : 5);
      const ticks = [];
      for (let k = 0; k * step <= scaleMax * 1.0001; k++) ticks.push(k * step);
      const stops = RAMP.map((c, k) => `${c} ${(100 * k / (RAMP.length - 1)).toFixed(1)}%`).join(', ');
      let dec = 0;
      while (dec < 4 && Math.abs(step * 10 ** dec - Math.round(step * 10 ** dec)) > 1e-6) dec++;
      const item = (sw, color, text) => `<div class="item"><span class="sw ${sw}" style="color:${color}"></span><span>${text}</span></div>`;
      let html = !nTags ? '' : `<div class="title">tag uncertainty |&sigma;| = &radic;(&sigma;x&sup2;+&sigma;y&sup2;+&sigma;z&sup2;), metres</div>` +
        `<div class="bar" style="background:linear-gradient(to right, ${stops})"></div><div class="ticks">` +
        ticks.map((v, k) => `<span style="left:${(100 * v / scaleMax).toFixed(2)}%">${v.toFixed(dec)}${k === ticks.length - 1 && Math.abs(v - scaleMax) < 1e-9 ? '+' : ''}</span>`).join('') + '</div>';
      if (nTags) html += item('disc', rgbCss(rampRgb(0.15)), 'tag marker, coloured by |&sigma;| (beyond the bar: red)');
      if (nTags) html += item('blob', rgbCss(rampRgb(0.55)), 'one-sigma ellipsoid');
      if (errorLines) html += item('line', cssHex(COLORS.error), `estimate &rarr; truth error line, dot: truth (${fmtInt(truthCount)})`);
      if (trajectoryLine) html += item('line', cssHex(COLORS.trajectory), 'reader trajectory');
      if (zoneLines) html += item('box', cssHex(COLORS.zone), 'zone / fixture');
      if (nTags) html += item('ring', cssHex(COLORS.match), 'search match') + item('ring', cssHex(COLORS.selected), 'selected tag');
      $('legend').innerHTML = html;
      $('legend').hidden = !html;
    }
    {
      const parts = [`<b>${fmtInt(nTags)}</b> tag${nTags === 1 ? '' : 's'}`];
      if (tw.cloud) {
        const src = tw.cloud.sourcePoints;
        parts.push(`<b>${fmtInt(tw.cloud.count)}</b>${src && src !== tw.cloud.count ? ` of ${fmtInt(src)}` : ''} points` + (tw.cloud.voxelM ? ` (voxel ${fmtLen(tw.cloud.voxelM)})` : ''));
      } else parts.push('no cloud');
      parts.push(`${fmtInt(tw.zones.length)} zone${tw.zones.length === 1 ? '' : 's'}`);
      if (tw.trajectory) parts.push(`${fmtInt(tw.trajectory.length)} poses`);
      parts.push(`<b>${fmtInt(tw.skipped.length)}</b> skipped`);
      $('summary').innerHTML = parts.join(' &middot; ');
      $('generator').textContent = [tw.generator, `schema ${tw.schema}`, 'three.js r160'].filter(Boolean).join(' \u00b7 ');
      if (nTags === 0) {
        showMessage('No localized tags in this twin.' + (tw.skipped.length ? ' What was skipped is listed in the side bar.' : ''), 'info');
        for (const id of ['t-tags', 't-ellipsoids', 'tag-size']) $(id).disabled = true;
      }
      api.skippedCount = tw.skipped.length;
    }
    {
      const details = $('skipped'), box = $('skipped-list');
      $('skipped-count').textContent = fmtInt(tw.skipped.length);
      let shown = 0;
      const more = () => {
        const n = Math.min(tw.skipped.length, shown + 200);
        let html = '';
        for (let k = shown; k < n; k++) html += `<div class="skip"><div class="what">${escapeHtml(tw.skipped[k].what)}</div><div class="reason">${escapeHtml(tw.skipped[k].reason)}</div></div>`;
        box.querySelector('.more')?.remove();
        box.insertAdjacentHTML('beforeend', html + (n < tw.skipped.length ? `<div class="more"><button type="button" class="link small">show more (${fmtInt(tw.skipped.length - n)} not shown)</button></div>` : ''));
        shown = n;
      };
      if (!tw.skipped.length) box.innerHTML = '<div class="muted small">nothing was skipped</div>';
      details.addEventListener('toggle', () => { if (details.open && shown === 0 && tw.skipped.length) more(); });
      if (nTags === 0 && tw.skipped.length) details.open = true; // nothing to show: say why
      box.addEventListener('click', (e) => { if (e.target.closest('.more')) more(); });
    }

    // ------------------------------------------------------------ api
    Object.defineProperty(api, 'markerCount', { get: () => (tagsOn && markers.parent === scene ? markers.count : 0), enumerable: true });
    Object.defineProperty(api, 'selected', { get: () => (selectedIdx === null ? null : tags[selectedIdx].epc), enumerable: true });
    /** Page position (CSS px) of a tag's marker, or null when behind the camera, outside the view or under an overlay. */
    api.screenPosition = (epc) => {
      const i = epcIndex.get(epc);
      if (i === undefined || !tagsOn) return null;
      camera.updateMatrixWorld();
      projV.fromArray(tagPos, 3 * i).applyMatrix4(camera.matrixWorldInverse);
      if (projV.z > -camera.near) return null;
      projV.applyMatrix4(camera.projectionMatrix);
      if (Math.abs(projV.x) > 1 || Math.abs(projV.y) > 1) return null;
      const rect = canvas.getBoundingClientRect();
      const x = rect.left + (projV.x + 1) / 2 * rect.width, y = rect.top + (1 - projV.y) / 2 * rect.height;
      if (document.elementFromPoint(x, y) !== canvas) return null;
      return { x, y };
    };
    /** EPC a click at this page point (CSS px) would select, or null. */
    api.pickAt = (x, y) => { const i = pickIndex(x, y); return i === null ? null : tags[i].epc; };
    /** Selects a tag by EPC (and frames it unless opts.frame === false); false if unknown. */
    api.select = (epc, opts = {}) => {
      if (epc === null) { selectIndex(null); return true; }
      const i = epcIndex.get(epc);
      if (i === undefined) return false;
      selectIndex(i, { frame: opts.frame !== false });
      return true;
    };
    /** Runs the search box on a query; returns the number of matches. */
    api.search = (q) => { searchInput.value = q; return applySearch(q); };
    api.epcs = () => tags.map((t) => t.epc);
    /** What the last frame drew. */
    api.stats = () => ({
      cloudPoints: cloudCount,
      cloudDrawn: cloudPoints ? Math.min(cloudCount, cloudPoints.geometry.drawRange.count) : 0,
      ellipsoidsDrawn: ellipsoids.visible ? ellipsoids.count : 0,
      markersAsSpheres: markers.visible,
      fullDetail: lod.full,
      lodScale: lod.scale,
      fullFrameMs: lod.fullFrameMs === null ? null : Math.round(lod.fullFrameMs),
      drawCalls: renderer.info.render.calls,
      triangles: renderer.info.render.triangles,
      points: renderer.info.render.points,
      lines: renderer.info.render.lines,
    });
    api.resetView = () => resetView(false);
    /**
     * Frames per second over `ms` milliseconds while the view slowly auto-rotates
     * (so every frame really renders, with the level of detail of a moving
     * camera); the camera is put back afterwards. Resolves to {fps, frames, ms,
     * meanRenderMs (CPU time in renderer.render), meanCloudPoints (points drawn
     * per frame), cloudPoints, fullFrameMs (one frame of everything, GPU
     * included, measured after the run)}.
     */
    api.frameStats = (ms = 2000) => new Promise((resolve) => {
      const savedPos = camera.position.clone(), savedTarget = controls.target.clone();
      controls.autoRotate = true;
      controls.autoRotateSpeed = 4;
      let frames = -1, start = 0, renderMs = 0, points = 0;
      continuous++;
      frameHook = (now, dt, drawn) => {
        if (frames < 0) { frames = 0; start = now; return; } // the first frame only starts the clock
        frames++;
        renderMs += dt;
        points += drawn;
        if (now - start >= ms) {
          frameHook = null;
          continuous--;
          controls.autoRotate = false;
          const elapsed = now - start;
          moveCamera(savedTarget, savedPos, false);
          renderFull().then((full) => resolve({
            fps: Math.round(10 * frames * 1000 / elapsed) / 10,
            frames,
            ms: Math.round(elapsed),
            meanRenderMs: Math.round(100 * renderMs / frames) / 100,
            meanCloudPoints: Math.round(points / frames),
            cloudPoints: cloudCount,
            fullFrameMs: Math.round(full),
          }));
        }
      };
      requestRender();
    });
    /** Resolves once a frame with everything drawn (no level of detail) is on screen. */
    api.settled = () => new Promise((resolve) => {
      const check = () => {
        if (api.ready && lod.full && !rafPending && !tween && !dragging && continuous === 0 && !lod.refineTimer) {
          gpuDone(performance.now()).then(() => requestAnimationFrame(() => requestAnimationFrame(() => resolve(true))));
        } else setTimeout(check, 50);
      };
      check();
    });

    // ------------------------------------------------------------ first frame
    /** Compiles the shaders, renders everything and waits for it; ready once that frame is on screen. */
    function firstFrame() {
      const c0 = performance.now();
      renderer.compile(scene, camera);
      api.timings.compileMs = Math.round(performance.now() - c0);
      updateLabels();
      renderFull().then((ms) => {
        api.timings.fullFrameMs = Math.round(ms);
        lod.scale = clamp(LOD_TARGET_MS / Math.max(ms, 1), 0.002, 1);
        requestAnimationFrame(() => requestAnimationFrame(() => {
          api.loadMs = Math.round(performance.now());
          api.ready = true;
          document.documentElement.dataset.ready = 'true';
          window.dispatchEvent(new Event('tagtwin-ready'));
        }));
      });
    }
    resize();
    resetView(false);
    api.timings.setupMs = Math.round(performance.now() - t0);
  }

  function start() {
    try {
      main();
    } catch (e) {
      fail(e && e.message ? e.message : String(e));
    }
  }
  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', start);
  else start();
})();
