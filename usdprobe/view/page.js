/* usdprobe view: the page's program.
 *
 * A classic script: three.js and OrbitControls are inlined as text (script elements of type
 * text/plain) and imported from blob URLs, so the page needs neither a network nor a server.
 * The scene is the JSON record #usdprobe-meta; its arrays are typed arrays viewing one blob
 * (#usdprobe-data: zlib, base64), inflated with the browser's DecompressionStream. Positions
 * are 16-bit, normalised over each prim's bounds: the mesh's position and scale put them back.
 *
 * Colours: the probe palette and the sky grey come from usdprobe in linear Rec.709; vertex
 * colours are given linear and three.js writes sRGB, so a surface shown in the default
 * (unshaded) mode has exactly the legend's colour. window.usdprobeView is the test hook.
 */
(function () {
  'use strict';
  const hook = (window.usdprobeView = { ready: false, error: null, firstFrameMs: null });
  const $ = (id) => document.getElementById(id);

  main().catch((error) => {
    hook.error = String((error && error.stack) || error);
    $('loading').textContent = 'This page could not start: ' + error;
    console.error(error);
  });

  async function main() {
    const timings = (hook.timings = { start: performance.now() });
    const meta = JSON.parse($('usdprobe-meta').textContent);
    const { THREE, OrbitControls } = await loadThree();
    timings.three = performance.now();
    const data = await decode(meta);
    timings.data = performance.now();
    const view = new View(meta, data, THREE, OrbitControls);
    view.start();
  }

  // -- loading -------------------------------------------------------------------------------

  async function loadThree() {
    const url = (text) => URL.createObjectURL(new Blob([text], { type: 'text/javascript' }));
    const text = (id) => $(id).textContent;
    const core = url(text('three-core'));
    const module = url(text('three-module').split('"./three.core.min.js"').join(JSON.stringify(core)));
    const orbit = url(text('three-orbit').split("'three'").join(JSON.stringify(module)));
    const THREE = await import(module);
    const { OrbitControls } = await import(orbit);
    return { THREE, OrbitControls };
  }

  const ARRAYS = { float32: Float32Array, uint32: Uint32Array, uint16: Uint16Array, uint8: Uint8Array };

  // Every buffer from the one compressed blob, each a typed array viewing it in place.
  async function decode(meta) {
    const text = $('usdprobe-data').textContent.trim();
    let bytes;
    if (typeof Uint8Array.fromBase64 === 'function') {
      bytes = Uint8Array.fromBase64(text);
    } else {
      bytes = new Uint8Array(await (await fetch('data:application/octet-stream;base64,' + text)).arrayBuffer());
    }
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream('deflate'));
    const blob = await new Response(stream).arrayBuffer();
    if (blob.byteLength < meta.dataBytes) throw new Error(`the page's data holds ${blob.byteLength} bytes, expected ${meta.dataBytes}`);
    return meta.buffers.map((b) => new ARRAYS[b.dtype](blob, b.offset, b.length));
  }

  // -- colours -------------------------------------------------------------------------------

  // Viridis (sRGB), interpolated in sRGB as a CSS gradient is, for weights in [0, 1].
  const RAMP_STOPS = ['#440154', '#3b528b', '#21918c', '#5ec962', '#fde725'];
  const RAMP_SIZE = 1024;

  function srgbToLinear(c) {
    return c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4);
  }

  function linearToSrgb(c) {
    c = Math.min(Math.max(c, 0), 1);
    return c <= 0.0031308 ? c * 12.92 : 1.055 * Math.pow(c, 1 / 2.4) - 0.055;
  }

  function hexRgb(hex) {
    return [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16) / 255);
  }

  function cssOf(linear) {
    return '#' + linear.map((c) => Math.round(linearToSrgb(c) * 255).toString(16).padStart(2, '0')).join('');
  }

  function rgb255(linear) {
    return linear.map((c) => Math.round(linearToSrgb(c) * 255));
  }

  const RAMP = (() => {
    const stops = RAMP_STOPS.map(hexRgb);
    const lut = new Float32Array(RAMP_SIZE * 3);
    for (let i = 0; i < RAMP_SIZE; i++) {
      const x = (i / (RAMP_SIZE - 1)) * (stops.length - 1);
      const j = Math.min(Math.floor(x), stops.length - 2);
      const f = x - j;
      for (let c = 0; c < 3; c++) lut[i * 3 + c] = srgbToLinear(stops[j][c] * (1 - f) + stops[j + 1][c] * f);
    }
    return lut;
  })();

  function rampAt(t, out, o) {
    const i = Math.round(Math.min(Math.max(Number.isFinite(t) ? t : 0, 0), 1) * (RAMP_SIZE - 1)) * 3;
    out[o] = RAMP[i]; out[o + 1] = RAMP[i + 1]; out[o + 2] = RAMP[i + 2];
  }

  const HALF = (() => {
    const table = new Float32Array(65536);
    for (let h = 0; h < 65536; h++) {
      const s = h & 0x8000 ? -1 : 1, e = (h >> 10) & 0x1f, m = h & 0x3ff;
      table[h] = e === 0 ? s * m * Math.pow(2, -24) : e === 31 ? (m ? NaN : s * Infinity) : s * (1 + m / 1024) * Math.pow(2, e - 15);
    }
    return table;
  })();

  // The slot a row is coloured by in 'dominant' mode: the largest weight (the first slot of
  // equal ones), or -1 for the sky when its weight is larger still.
  function dominantSlot(weights, sky, r, k) {
    let best = -1, bestWeight = -Infinity;
    for (let s = 0; s < k; s++) {
      const w = weights[r * k + s];
      if (w > bestWeight) { bestWeight = w; best = s; }
    }
    return best >= 0 && !(sky[r] > bestWeight) ? best : -1;
  }

  // -- the view ------------------------------------------------------------------------------

  class View {
    constructor(meta, data, THREE, OrbitControls) {
      this.meta = meta; this.data = data; this.THREE = THREE; this.OrbitControls = OrbitControls;
      this.frame = 0;
      this.mode = 'dominant';
      this.probe = meta.probes.length ? 0 : -1;
      this.selected = null;
      this.pending = false;
      this.attributes = new Map();
      this.probeColours = meta.probes.map((p) => p.colour);
      this.sky = meta.sky.colour;
    }

    start() {
      const THREE = this.THREE, meta = this.meta;
      const canvas = $('canvas');
      this.canvas = canvas;
      this.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
      this.renderer.setPixelRatio(window.devicePixelRatio || 1);
      this.renderer.outputColorSpace = THREE.SRGBColorSpace;
      this.scene = new THREE.Scene();
      this.scene.background = new THREE.Color('#1e2127');
      this.lights = new THREE.Group();
      this.lights.add(new THREE.HemisphereLight(0xffffff, 0x555555, 2.2));
      const sun = new THREE.DirectionalLight(0xffffff, 1.2);
      sun.position.set(1, 2, 3);
      this.lights.add(sun);
      this.lights.visible = false;
      this.scene.add(this.lights);
      this.camera = new THREE.PerspectiveCamera(45, 1, 0.01, 1000);
      if (meta.upAxis === 'Z') this.camera.up.set(0, 0, 1);
      this.controls = new this.OrbitControls(this.camera, canvas);
      this.controls.addEventListener('change', () => this.requestRender());
      this.raycaster = new THREE.Raycaster();

      this.buildPrims();
      this.buildProbes();
      this.buildMarker();
      this.frameCamera();
      this.buildPanels();
      this.bindEvents();
      this.setFrame(0, false);
      this.resize();
      this.noteHiddenBackFaces();
      hook.timings.built = performance.now();
      this.render();
      hook.timings.rendered = performance.now();
      $('loading').remove();
      requestAnimationFrame(() => {
        hook.firstFrameMs = performance.now();
        hook.ready = true;
      });
      this.installHook();
    }

    // -- data ------------------------------------------------------------------------------

    buffer(id) {
      return id === null || id === undefined ? null : this.data[id];
    }

    attribute(id, size, normalized = false) {
      const key = id + ':' + size;
      if (!this.attributes.has(key)) this.attributes.set(key, new this.THREE.BufferAttribute(this.buffer(id), size, normalized));
      return this.attributes.get(key);
    }

    // A prim's frame is stored quantised over its bounds: world = origin + stored · scale.
    placeFrame(prim, fr) {
      for (const object of [prim.mesh, prim.dots]) {
        object.position.set(fr.origin[0], fr.origin[1], fr.origin[2]);
        object.scale.set(fr.scale[0], fr.scale[1], fr.scale[2]);
        object.updateMatrixWorld(true);
      }
    }

    dotsOf(prim, f) {
      const fr = prim.record.frames[f];
      if (!fr || fr.loose === null) return null;
      if (!prim.dotGeometries[f]) {
        const g = this.geometryOf(prim, f), d = new this.THREE.BufferGeometry();
        d.setAttribute('position', g.getAttribute('position'));
        d.setAttribute('color', g.getAttribute('color'));
        d.setIndex(this.attribute(fr.loose, 1));
        d.computeBoundingSphere();
        prim.dotGeometries[f] = d;
      }
      return prim.dotGeometries[f];
    }

    worldBox(fr) {
      const THREE = this.THREE;
      const lo = new THREE.Vector3(...fr.origin);
      return new THREE.Box3(lo, lo.clone().add(new THREE.Vector3(...fr.scale)));
    }

    vertexPosition(prim, f, v) {
      const g = this.geometryOf(prim, f), fr = prim.record.frames[f];
      const p = new this.THREE.Vector3().fromBufferAttribute(g.getAttribute('position'), v);
      return p.multiply(new this.THREE.Vector3(...fr.scale)).add(new this.THREE.Vector3(...fr.origin));
    }

    // The binding row a vertex shows, and the element (point or instance) a row holds.
    rowOfVertex(fr, v) {
      const rows = this.buffer(fr.vertexRows);
      return rows ? rows[v] : v;
    }

    elementOfRow(fr, r) {
      const elements = this.buffer(fr.rowElements);
      return elements ? elements[r] : r;
    }

    rowOfElement(fr, element) {
      const elements = this.buffer(fr.rowElements);
      if (!elements) return element < fr.rows ? element : -1;
      let lo = 0, hi = elements.length - 1;
      while (lo <= hi) {
        const mid = (lo + hi) >> 1;
        if (elements[mid] === element) return mid;
        if (elements[mid] < element) lo = mid + 1; else hi = mid - 1;
      }
      return -1;
    }

    // -- prims -----------------------------------------------------------------------------

    buildPrims() {
      const THREE = this.THREE;
      this.prims = this.meta.prims.map((record, index) => {
        const material = new THREE.MeshBasicMaterial({ vertexColors: !record.texture });
        const mesh = new THREE.Mesh(new THREE.BufferGeometry(), material);
        mesh.userData.prim = index;
        mesh.visible = false;
        this.scene.add(mesh);
        // Vertices no triangle uses after decimation (instances as points): drawn as dots.
        const dots = new THREE.Points(new THREE.BufferGeometry(), new THREE.PointsMaterial({
          vertexColors: !record.texture, color: record.texture ? 0x999999 : 0xffffff, size: 4, sizeAttenuation: false }));
        dots.userData.prim = index;
        dots.visible = false;
        this.scene.add(dots);
        const prim = { record, index, mesh, dots, material, geometries: [], dotGeometries: [], colouredAs: [], texture: null };
        if (record.texture) prim.texture = this.buildTexture(record.texture);
        return prim;
      });
      this.setCulling(true);
    }

    buildTexture(info) {
      const THREE = this.THREE;
      const pixels = new Uint8Array(info.size * info.size * 4);
      const texture = new THREE.DataTexture(pixels, info.size, info.size, THREE.RGBAFormat, THREE.UnsignedByteType);
      texture.colorSpace = THREE.SRGBColorSpace;
      texture.magFilter = THREE.NearestFilter;
      texture.minFilter = THREE.NearestFilter;
      texture.generateMipmaps = false;
      texture.flipY = false;
      const half = this.buffer(info.half);
      const texels = info.size * info.size, c = info.channels;
      const weights = new Float32Array(texels * (c - 1)), sky = new Float32Array(texels);
      for (let t = 0; t < texels; t++) {
        for (let s = 0; s < c - 1; s++) weights[t * (c - 1) + s] = HALF[half[t * c + s]];
        sky[t] = HALF[half[t * c + c - 1]];
      }
      return { texture, pixels, weights, sky, info, colouredAs: null };
    }

    geometryOf(prim, f) {
      const fr = prim.record.frames[f];
      if (!fr) return null;
      if (!prim.geometries[f]) {
        const THREE = this.THREE;
        const g = new THREE.BufferGeometry();
        g.setAttribute('position', this.attribute(fr.positions, 3, true));
        g.setIndex(this.attribute(fr.index, 1));
        if (fr.uv !== null) g.setAttribute('uv', this.attribute(fr.uv, 2));
        g.setAttribute('color', new THREE.BufferAttribute(new Float32Array(fr.vertices * 3), 3));
        g.computeBoundingBox();
        g.computeBoundingSphere();
        prim.geometries[f] = g;
      }
      return prim.geometries[f];
    }

    modeKey() {
      return this.mode + ':' + (this.mode === 'weight' ? this.probe : '');
    }

    // Colours (linear) of `rows` binding rows into `out` at row r → out[3r..3r+2].
    colourRows(targets, weights, sky, rows, out) {
      const k = targets.length, mode = this.mode, skyColour = this.sky;
      const slotOfProbe = targets.indexOf(this.probe);
      for (let r = 0; r < rows; r++) {
        const o = r * 3;
        if (mode === 'dominant') {
          const s = dominantSlot(weights, sky, r, k);
          const c = s < 0 ? skyColour : this.probeColours[targets[s]];
          out[o] = c[0]; out[o + 1] = c[1]; out[o + 2] = c[2];
        } else if (mode === 'weight') {
          rampAt(slotOfProbe < 0 ? 0 : weights[r * k + slotOfProbe], out, o);
        } else if (mode === 'sky') {
          rampAt(sky[r], out, o);
        } else {
          let R = sky[r] * skyColour[0], G = sky[r] * skyColour[1], B = sky[r] * skyColour[2];
          for (let s = 0; s < k; s++) {
            const w = weights[r * k + s], c = this.probeColours[targets[s]];
            R += w * c[0]; G += w * c[1]; B += w * c[2];
          }
          out[o] = R; out[o + 1] = G; out[o + 2] = B;
        }
      }
    }

    colourPrim(prim, f) {
      const key = this.modeKey();
      const fr = prim.record.frames[f];
      if (!fr) return;
      if (prim.texture) {
        const t = prim.texture;
        if (t.colouredAs !== key) {
          const texels = t.info.size * t.info.size;
          const linear = new Float32Array(texels * 3);
          this.colourRows(prim.record.targets, t.weights, t.sky, texels, linear);
          for (let i = 0; i < texels; i++) {
            for (let c = 0; c < 3; c++) t.pixels[i * 4 + c] = Math.round(linearToSrgb(linear[i * 3 + c]) * 255);
            t.pixels[i * 4 + 3] = 255;
          }
          t.texture.needsUpdate = true;
          t.colouredAs = key;
        }
        return;
      }
      if (prim.colouredAs[f] === key) return;
      const g = this.geometryOf(prim, f);
      const rowColours = new Float32Array(fr.rows * 3);
      this.colourRows(prim.record.targets, this.buffer(fr.weights), this.buffer(fr.sky), fr.rows, rowColours);
      const colours = g.getAttribute('color');
      const out = colours.array, rows = this.buffer(fr.vertexRows);
      if (!rows && fr.rows === fr.vertices) {
        out.set(rowColours);
      } else {
        for (let v = 0; v < fr.vertices; v++) {
          const r = (rows ? rows[v] : 0) * 3;
          out[v * 3] = rowColours[r]; out[v * 3 + 1] = rowColours[r + 1]; out[v * 3 + 2] = rowColours[r + 2];
        }
      }
      colours.needsUpdate = true;
      prim.colouredAs[f] = key;
    }

    setCulling(on) {
      const THREE = this.THREE;
      for (const prim of this.prims) {
        prim.material.side = on && !prim.record.doubleSided && prim.record.kind !== 'instance' &&
          prim.record.kind !== 'pointInstancer' ? THREE.FrontSide : THREE.DoubleSide;
        prim.material.needsUpdate = true;
      }
    }

    // Single-sided prims that (almost) all face away from the first view are hidden by culling:
    // say so beside the check box (a floor authored facing down, seen from above).
    noteHiddenBackFaces() {
      const eye = this.camera.position, hidden = [];
      for (const prim of this.prims) {
        const fr = prim.record.frames[this.frame];
        if (!fr || prim.material.side !== this.THREE.FrontSide) continue;
        const q = this.buffer(fr.positions), index = this.buffer(fr.index), o = fr.origin, k = fr.scale;
        let away = 0, total = 0;
        const p = (v, axis) => o[axis] + (q[v * 3 + axis] / 65535) * k[axis];
        for (let t = 0; t < index.length; t += 3) {
          const a = index[t], b = index[t + 1], c = index[t + 2];
          const ax = p(a, 0), ay = p(a, 1), az = p(a, 2);
          const ux = p(b, 0) - ax, uy = p(b, 1) - ay, uz = p(b, 2) - az;
          const vx = p(c, 0) - ax, vy = p(c, 1) - ay, vz = p(c, 2) - az;
          const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
          const area = Math.hypot(nx, ny, nz);
          total += area;
          if (nx * (eye.x - ax) + ny * (eye.y - ay) + nz * (eye.z - az) < 0) away += area;
        }
        if (total > 0 && away > 0.9 * total) hidden.push(prim.record.path);  // (a closed shell: half)
      }
      const tip = $('cull-note');
      tip.hidden = !hidden.length;
      tip.textContent = `${hidden.length} single-sided prim${hidden.length === 1 ? '' : 's'} face${hidden.length === 1 ? 's' : ''} away from this view and ${hidden.length === 1 ? 'is' : 'are'} hidden (untick to see ${hidden.length === 1 ? 'it' : 'them'})`;
      tip.title = hidden.join('\n');
      hook.hiddenBackFaces = hidden;
    }

    setShading(on) {
      const THREE = this.THREE;
      this.lights.visible = on;
      for (const prim of this.prims) {
        const old = prim.material;
        const Material = on ? THREE.MeshLambertMaterial : THREE.MeshBasicMaterial;
        prim.material = new Material({ vertexColors: old.vertexColors, side: old.side, map: old.map });
        prim.mesh.material = prim.material;
        old.dispose();
        if (on) for (const g of prim.geometries) if (g && !g.getAttribute('normal')) g.computeVertexNormals();
      }
    }

    // -- probes ----------------------------------------------------------------------------

    buildProbes() {
      const THREE = this.THREE;
      this.probes = this.meta.probes.map((record, index) => {
        const colour = new THREE.Color().setRGB(...record.colour, THREE.LinearSRGBColorSpace);
        const group = new THREE.Group();
        const frames = record.frames.map((fr) => {
          const lines = {};
          for (const which of ['outer', 'inner']) {
            const segments = this.buffer(fr[which]);
            if (!segments) continue;
            const g = new THREE.BufferGeometry();
            g.setAttribute('position', new THREE.BufferAttribute(segments, 3));
            const material = which === 'outer' ? new THREE.LineBasicMaterial({ color: colour })
              : new THREE.LineDashedMaterial({ color: colour, dashSize: 1, gapSize: 1, transparent: true, opacity: 0.8 });
            const line = new THREE.LineSegments(g, material);
            if (which === 'inner') line.computeLineDistances();
            line.visible = false;
            group.add(line);
            lines[which] = line;
          }
          return lines;
        });
        this.scene.add(group);
        const label = document.createElement('div');
        label.style.borderLeftColor = cssOf(record.colour);
        label.textContent = `${record.name} · importance ${record.importance ?? '–'} · ${this.meta.options.rule}`;
        $('labels').appendChild(label);
        return { record, index, group, frames, label };
      });
    }

    buildMarker() {
      const THREE = this.THREE;
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3), 3));
      this.marker = new THREE.Points(g, new THREE.PointsMaterial({ color: 0xffffff, size: 9, sizeAttenuation: false, depthTest: false }));
      this.marker.renderOrder = 10;
      this.marker.visible = false;
      this.scene.add(this.marker);
      this.highlight = new THREE.Box3Helper(new THREE.Box3(), 0xffffff);
      this.highlight.visible = false;
      this.scene.add(this.highlight);
    }

    // -- frames ----------------------------------------------------------------------------

    setFrame(f, render = true) {
      this.frame = f;
      for (const prim of this.prims) {
        const g = this.geometryOf(prim, f);
        prim.mesh.visible = !!g;
        if (!g) { prim.dots.visible = false; continue; }
        prim.mesh.geometry = g;
        const dots = this.dotsOf(prim, f);
        prim.dots.visible = !!dots;
        if (dots) prim.dots.geometry = dots;
        this.placeFrame(prim, prim.record.frames[f]);
        prim.material.map = prim.texture ? prim.texture.texture : null;
        prim.material.needsUpdate = true;
        this.colourPrim(prim, f);
      }
      this.updateProbes();
      const times = this.meta.times;
      $('time-label').textContent = times.length > 1 ? `time ${times[f]} (frame ${f + 1} of ${times.length})` : '';
      $('time').value = String(f);
      if (this.selected) this.showSelection();
      if (render) this.render();
    }

    updateProbes() {
      const volumes = $('show-volumes').checked, inner = $('show-inner').checked;
      const size = this.sceneSize || 1;
      for (const probe of this.probes) {
        probe.frames.forEach((lines, f) => {
          if (lines.outer) lines.outer.visible = volumes && f === this.frame;
          if (lines.inner) {
            lines.inner.visible = volumes && inner && f === this.frame;
            lines.inner.material.dashSize = size / 150;
            lines.inner.material.gapSize = size / 250;
          }
        });
      }
    }

    // -- camera ----------------------------------------------------------------------------

    sceneBox() {
      const THREE = this.THREE;
      const box = new THREE.Box3();
      for (const prim of this.prims) {
        const fr = prim.record.frames.find((x) => x && x.vertices);
        if (fr) box.union(this.worldBox(fr));
      }
      if (box.isEmpty()) {
        for (const probe of this.probes) for (const lines of probe.frames) {
          if (lines.outer) { lines.outer.geometry.computeBoundingBox(); box.union(lines.outer.geometry.boundingBox); }
        }
      }
      if (box.isEmpty()) box.set(new THREE.Vector3(-1, -1, -1), new THREE.Vector3(1, 1, 1));
      return box;
    }

    frameCamera(box) {
      const THREE = this.THREE;
      box = box || this.sceneBox();
      const centre = box.getCenter(new THREE.Vector3());
      const radius = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1e-6);
      if (!this.sceneSize) this.sceneSize = radius * 2;
      const direction = this.meta.upAxis === 'Z' ? new THREE.Vector3(0.55, -1.0, 0.95) : new THREE.Vector3(0.55, 0.95, 1.0);
      direction.normalize();
      const distance = radius / Math.sin(THREE.MathUtils.degToRad(this.camera.fov / 2)) * 1.05;
      this.camera.position.copy(centre).addScaledVector(direction, distance);
      this.camera.near = Math.max(distance / 1000, radius / 1e4);
      this.camera.far = distance + radius * 20;
      this.camera.updateProjectionMatrix();
      this.controls.target.copy(centre);
      this.controls.update();
    }

    // -- drawing ---------------------------------------------------------------------------

    resize() {
      const rect = this.canvas.getBoundingClientRect();
      this.renderer.setSize(Math.max(1, rect.width), Math.max(1, rect.height), false);
      this.camera.aspect = Math.max(1, rect.width) / Math.max(1, rect.height);
      this.camera.updateProjectionMatrix();
    }

    requestRender() {
      if (this.pending) return;
      this.pending = true;
      requestAnimationFrame(() => { this.pending = false; this.render(); });
    }

    render() {
      this.renderer.render(this.scene, this.camera);
      this.placeLabels();
    }

    placeLabels() {
      const THREE = this.THREE;
      const show = $('show-labels').checked && $('show-volumes').checked;
      const rect = this.canvas.getBoundingClientRect();
      const up = this.meta.upAxis === 'Z' ? 2 : 1;
      for (const probe of this.probes) {
        const lines = probe.frames[this.frame] && probe.frames[this.frame].outer;
        if (!show || !lines) { probe.label.style.display = 'none'; continue; }
        if (!lines.geometry.boundingBox) lines.geometry.computeBoundingBox();
        const box = lines.geometry.boundingBox;
        const top = box.getCenter(new THREE.Vector3());
        top.setComponent(up, box.max.getComponent(up));
        const p = top.project(this.camera);
        if (p.z < -1 || p.z > 1) { probe.label.style.display = 'none'; continue; }
        probe.label.style.display = '';
        probe.label.style.left = ((p.x + 1) / 2) * rect.width + 'px';
        probe.label.style.top = ((1 - p.y) / 2) * rect.height + 'px';
      }
    }

    // -- picking ---------------------------------------------------------------------------

    hitAt(clientX, clientY) {
      const THREE = this.THREE;
      const rect = this.canvas.getBoundingClientRect();
      const ndc = new THREE.Vector2(((clientX - rect.left) / rect.width) * 2 - 1, -((clientY - rect.top) / rect.height) * 2 + 1);
      this.raycaster.setFromCamera(ndc, this.camera);
      this.raycaster.params.Points.threshold = (this.sceneSize || 1) / 400;
      const objects = [];
      for (const p of this.prims) {
        if (p.mesh.visible) objects.push(p.mesh);
        if (p.dots.visible) objects.push(p.dots);
      }
      const hits = this.raycaster.intersectObjects(objects, false);
      return hits.length ? hits[0] : null;
    }

    pick(clientX, clientY) {
      const hit = this.hitAt(clientX, clientY);
      if (!hit) { this.selected = null; this.marker.visible = false; this.showSelection(); this.render(); return null; }
      const prim = this.prims[hit.object.userData.prim];
      const fr = prim.record.frames[this.frame];
      let vertex = hit.object.isPoints ? hit.index : hit.face.a, best = Infinity;
      for (const v of hit.object.isPoints ? [] : [hit.face.a, hit.face.b, hit.face.c]) {
        const d = this.vertexPosition(prim, this.frame, v).distanceToSquared(hit.point);
        if (d < best) { best = d; vertex = v; }
      }
      const row = this.rowOfVertex(fr, vertex);
      const element = this.elementOfRow(fr, row);
      const texel = prim.texture && hit.uv ? this.texelAt(prim, hit.uv.x, hit.uv.y) : null;
      this.selected = { prim: prim.index, element, vertex, hit: [hit.point.x, hit.point.y, hit.point.z], uv: hit.uv ? [hit.uv.x, hit.uv.y] : null, texel };
      this.showSelection();
      this.render();
      return this.selection();
    }

    texelAt(prim, u, v) {
      const info = prim.texture.info;
      const col = Math.min(info.size - 1, Math.max(0, Math.floor(u * info.size)));
      const row = Math.min(info.size - 1, Math.max(0, Math.floor(v * info.size)));  // from the bottom
      const t = row * info.size + col, k = info.channels - 1;
      const values = [];
      for (let s = 0; s < k; s++) values.push(prim.texture.weights[t * k + s]);
      return { col: col * info.step + (info.step >> 1), row: (info.size - 1 - row) * info.step + (info.step >> 1), weights: values, sky: prim.texture.sky[t] };
    }

    // The selected element's values at the current frame.
    selection() {
      const s = this.selected;
      if (!s) return null;
      const prim = this.prims[s.prim], record = prim.record;
      const fr = record.frames[this.frame];
      const out = { path: record.path, kind: record.kind, element: s.element, frame: this.frame, time: this.meta.times[this.frame],
        texel: s.texel, uv: s.uv, hit: s.hit, weights: {}, slots: [], sky: null, position: null };
      if (!fr) return out;
      const row = record.kind === 'instance' ? 0 : this.rowOfElement(fr, s.element);
      if (row < 0) return out;
      const k = record.targets.length, weights = this.buffer(fr.weights);
      record.targets.forEach((probe, slot) => {
        const value = weights[row * k + slot];
        out.weights[this.meta.probes[probe].path] = value;
        out.slots.push({ slot, probe: this.meta.probes[probe].path, weight: value });
      });
      out.sky = this.buffer(fr.sky)[row];
      // a point: where it is at this frame (the points may move); an instance: where it was hit
      const v = record.kind === 'mesh' || record.kind === 'skinnedMesh' ? this.vertexOfElement(fr, s.element)
        : s.vertex < fr.vertices ? s.vertex : -1;
      if (v >= 0) out.position = this.vertexPosition(prim, this.frame, v).toArray();
      out.explanation = fr.explanations[String(record.perInstance ? s.element : 0)] || null;
      return out;
    }

    vertexOfElement(fr, element) {
      const row = this.rowOfElement(fr, element);
      if (row < 0) return -1;
      const rows = this.buffer(fr.vertexRows);
      if (!rows) return row;
      for (let v = 0; v < rows.length; v++) if (rows[v] === row) return v;
      return -1;
    }

    // -- panels ----------------------------------------------------------------------------

    buildPanels() {
      const meta = this.meta;
      $('title').textContent = meta.source;
      const o = meta.options;
      const parts = [`rule ${o.rule}`, `rotation ${o.rotation}`, `scale ${o.scale}`, `${o.mode} bake`,
        `${meta.prims.length} prims`, `${meta.probes.length} probes`];
      if (meta.times.length > 1) parts.push(`${meta.points.toLocaleString('en')} points over ${meta.times.length} frames`);
      else parts.push(`${meta.points.toLocaleString('en')} points`, `time ${meta.times[0]}`);
      $('summary').textContent = parts.join(' · ') + (meta.bakedOnTheFly ? ' · baked on the fly' : '');
      for (const note of meta.notes) {
        const p = document.createElement('p');
        p.className = 'note';
        p.textContent = note;
        $('notes').appendChild(p);
      }
      const choice = $('probe-choice');
      meta.probes.forEach((p, i) => choice.appendChild(new Option(p.path, String(i))));
      if (meta.times.length > 1) {
        $('time-section').hidden = false;
        $('time').max = String(meta.times.length - 1);
      }
      this.buildLegend();
      this.buildProbeList();
      this.buildFindings();
      this.buildPrimList();
    }

    buildLegend() {
      const legend = $('legend');
      legend.textContent = '';
      $('probe-choice').hidden = this.mode !== 'weight';
      if (this.mode === 'dominant' || this.mode === 'blend') {
        for (const entry of this.legendEntries()) {
          const row = document.createElement('div');
          row.className = 'legend-row';
          row.dataset.path = entry.path || '';
          row.dataset.css = entry.css;
          const swatch = document.createElement('span');
          swatch.className = 'swatch';
          swatch.style.background = entry.css;
          row.append(swatch, entry.label);
          legend.appendChild(row);
        }
        if (this.mode === 'blend') legend.appendChild(text('div', 'each point Σ wᵢ·colourᵢ + sky·grey', 'muted'));
      } else {
        const what = this.mode === 'sky' ? 'sky weight' : `weight of ${this.meta.probes[this.probe] ? this.meta.probes[this.probe].path : '–'}`;
        legend.appendChild(text('div', what, 'muted'));
        const ramp = document.createElement('div');
        ramp.className = 'ramp';
        ramp.style.background = `linear-gradient(to right, ${RAMP_STOPS.join(', ')})`;
        legend.appendChild(ramp);
        const scale = document.createElement('div');
        scale.className = 'ramp-scale';
        scale.append(text('span', '0'), text('span', '0.5'), text('span', '1'));
        legend.appendChild(scale);
      }
    }

    legendEntries() {
      const entries = this.meta.probes.map((p) => ({ label: p.path, path: p.path, css: cssOf(p.colour), rgb: rgb255(p.colour) }));
      entries.push({ label: 'sky', path: null, css: cssOf(this.sky), rgb: rgb255(this.sky) });
      return entries;
    }

    buildProbeList() {
      const list = $('probe-list');
      const table = document.createElement('table');
      const head = table.insertRow();
      for (const h of ['probe', 'importance', 'blend', 'shape']) head.appendChild(text('th', h));
      for (const probe of this.probes) {
        const r = probe.record, row = table.insertRow();
        const cell = row.insertCell();
        const swatch = document.createElement('span');
        swatch.className = 'swatch';
        swatch.style.background = cssOf(r.colour);
        const button = linkButton(r.name, () => this.selectPath(r.path));
        button.title = r.path;
        cell.append(swatch, button);
        const reasons = r.frames.map((f) => f.reason).filter((x) => x);
        if (reasons.length) cell.appendChild(text('div', reasons[0], 'muted'));
        row.appendChild(text('td', r.importance ?? '–', 'num'));
        row.appendChild(text('td', r.blendDistance === null ? '–' : fmt(r.blendDistance), 'num'));
        row.appendChild(text('td', r.shape));
      }
      list.appendChild(table);
      list.appendChild(text('div', `volumes as rule ${this.meta.options.rule} weighs them; dashed: where a probe's own blend is full`, 'muted'));
    }

    buildFindings() {
      const box = $('findings');
      const findings = this.meta.findings;
      if (!findings.length) { box.appendChild(text('div', 'no findings', 'muted')); return; }
      const counts = {};
      for (const f of findings) counts[f.severity] = (counts[f.severity] || 0) + 1;
      box.appendChild(text('div', Object.entries(counts).map(([k, v]) => `${v} ${k}`).join(', '), 'muted'));
      for (const f of findings) {
        const div = document.createElement('div');
        div.className = 'finding';
        div.dataset.code = f.code;
        div.dataset.prim = f.prim;
        div.append(text('span', f.severity, 'sev ' + f.severity), text('b', f.code + ' '));
        div.appendChild(linkButton(f.path, () => this.selectPath(f.prim)));
        div.appendChild(text('div', f.message));
        box.appendChild(div);
      }
    }

    buildPrimList() {
      const box = $('prim-list');
      const details = document.createElement('details');
      details.appendChild(text('summary', `${this.meta.prims.length} bound prims (${this.meta.shown.toLocaleString('en')} of ${this.meta.points.toLocaleString('en')} points shown)`));
      for (const prim of this.prims) {
        const r = prim.record, div = document.createElement('div');
        div.appendChild(linkButton(r.path, () => this.selectPath(r.path)));
        div.appendChild(text('span', ` ${r.kindLabel}${r.texture ? ', textured' : ''}`, 'muted'));
        details.appendChild(div);
      }
      box.appendChild(details);
      if (this.meta.skipped.length) {
        const skipped = document.createElement('details');
        skipped.appendChild(text('summary', `${this.meta.skipped.length} prims not shown`));
        for (const s of this.meta.skipped) {
          const div = document.createElement('div');
          div.append(text('span', s.path, 'path'), text('div', s.reason, 'muted'));
          skipped.appendChild(div);
        }
        box.appendChild(skipped);
      }
    }

    showSelection() {
      const box = $('pick');
      box.textContent = '';
      box.className = '';
      const s = this.selection();
      if (!s) { box.className = 'muted'; box.textContent = 'Click a surface to see its probes, weights and sky, and why.'; return; }
      const prim = this.prims[this.selected.prim], record = prim.record;
      box.dataset.path = record.path;
      box.dataset.element = String(s.element);
      box.dataset.time = String(s.time);
      this.marker.visible = !!s.position;
      if (s.position) {
        this.marker.geometry.getAttribute('position').array.set(s.position);
        this.marker.geometry.getAttribute('position').needsUpdate = true;
        this.marker.geometry.computeBoundingSphere();
      }
      box.appendChild(text('h3', record.perInstance ? `${record.path}[${s.element}]` : record.path));
      const what = record.kind === 'instance' ? 'native instance: one constant tuple (area-weighted mean)'
        : record.perInstance ? `instance ${s.element} of ${record.elements}: its tuple (area-weighted mean)`
          : `point ${s.element} of ${record.elements}`;
      box.appendChild(text('div', `${record.kindLabel} · ${what} · time ${s.time}`, 'muted'));
      if (s.position) box.appendChild(text('div', `at (${s.position.map(fmt).join(', ')})`, 'muted'));
      if (s.sky === null) { box.appendChild(text('div', 'not drawn at this time')); return; }
      const table = document.createElement('table');
      table.className = 'weights';
      const head = table.insertRow();
      for (const h of ['slot', 'probe', 'weight']) head.appendChild(text('th', h, h === 'weight' ? 'num' : ''));
      for (const slot of s.slots) {
        const row = table.insertRow();
        row.appendChild(text('td', String(slot.slot)));
        const cell = row.insertCell();
        const swatch = document.createElement('span');
        swatch.className = 'swatch';
        const probe = this.meta.probes.find((p) => p.path === slot.probe);
        swatch.style.background = cssOf(probe.colour);
        cell.append(swatch, text('span', slot.probe, 'path'));
        const w = text('td', slot.weight.toFixed(6), 'num weight');
        w.dataset.probe = slot.probe;
        w.dataset.value = String(slot.weight);
        row.appendChild(w);
      }
      const skyRow = table.insertRow();
      skyRow.appendChild(text('td', ''));
      const skyCell = skyRow.insertCell();
      const skySwatch = document.createElement('span');
      skySwatch.className = 'swatch';
      skySwatch.style.background = cssOf(this.sky);
      skyCell.append(skySwatch, 'sky');
      const sky = text('td', s.sky.toFixed(6), 'num sky');
      sky.dataset.value = String(s.sky);
      skyRow.appendChild(sky);
      box.appendChild(table);
      box.appendChild(text('div', 'as the layer stores them (read back, not recomputed)', 'muted'));
      if (s.texel) {
        const t = s.texel;
        const values = t.weights.map((w, i) => `w${i} ${w.toFixed(4)}`).concat([`sky ${t.sky.toFixed(4)}`]);
        const div = text('div', `weights texture at this point (texel ${t.col}, ${t.row}): ${values.join(', ')}`, 'texel');
        div.dataset.values = JSON.stringify(t.weights.concat([t.sky]));
        box.appendChild(div);
      }
      this.showExplanation(box, s, record);
    }

    showExplanation(box, s, record) {
      box.appendChild(text('h3', 'Why'));
      const e = s.explanation;
      const command = `usdprobe inspect ${this.meta.source} --prim ${record.perInstance ? `'${record.path}[${s.element}]'` : record.path}` +
        (this.meta.times.length > 1 || this.meta.options.time !== 'earliest' ? ` --time ${s.time}` : '');
      if (!e) {
        box.appendChild(text('div', 'not explained on this page (too many prims); run:', 'muted'));
        box.appendChild(text('pre', command, 'command'));
        return;
      }
      box.appendChild(text('div', `rule ${e.rule}, rotation ${e.rotation}, scale ${e.scale}, surface area ${fmt(e.primArea)}`, 'muted'));
      if (!e.candidates.length) {
        box.appendChild(text('div', "no probe volume meets the prim's bounds: sky only"));
      } else {
        const table = document.createElement('table');
        table.className = 'why';
        const head = table.insertRow();
        const columns = ['rank', 'slot', 'probe', 'importance', 'volume', 'area inside', 'max w'];
        for (const h of columns) head.appendChild(text('th', h, h === 'probe' ? '' : 'num'));
        for (const c of e.candidates) {
          const row = table.insertRow();
          row.dataset.probe = c.probe;
          row.appendChild(text('td', String(c.rank), 'num'));
          row.appendChild(text('td', c.slot === null ? '-' : String(c.slot), 'num'));
          const name = text('td', c.probe.split('/').pop());
          name.title = c.probe;
          row.appendChild(name);
          row.appendChild(text('td', String(c.importance), 'num'));
          row.appendChild(text('td', fmt(c.volume), 'num'));
          row.appendChild(text('td', fmt(c.areaInside), 'num'));
          row.appendChild(text('td', c.maxWeight === null ? '-' : fmt(c.maxWeight), 'num'));
          const why = table.insertRow().insertCell();
          why.colSpan = columns.length;
          why.className = 'reason';
          why.textContent = c.reason;
        }
        box.appendChild(table);
        const bound = e.candidates.filter((c) => c.selected).sort((a, b) => a.rank - b.rank).map((c) => c.probe);
        box.appendChild(text('div', `binds: ${bound.length ? bound.join(', ') : 'nothing (sky only)'}`));
      }
      for (const note of e.notes) box.appendChild(text('div', 'note: ' + note, 'muted'));
      box.appendChild(text('div', 'the same as:', 'muted'));
      box.appendChild(text('pre', command, 'command'));
    }

    selectPath(path) {
      const THREE = this.THREE;
      const prim = this.prims.find((p) => p.record.path === path);
      if (prim) {
        const shown = prim.record.frames[this.frame] || prim.record.frames.find((x) => x);
        if (shown) {
          const box = this.worldBox(shown);
          this.highlight.box.copy(box);
          this.highlight.visible = true;
          this.frameCamera(box.clone().expandByScalar(box.getSize(new THREE.Vector3()).length() * 0.25));
          const fr = prim.record.frames[this.frame];
          this.selected = { prim: prim.index, element: fr ? this.elementOfRow(fr, 0) : 0, vertex: 0, hit: null, uv: null, texel: null };
          this.showSelection();
        }
        this.render();
        return true;
      }
      const probe = this.probes.find((p) => p.record.path === path);
      if (probe) {
        const lines = probe.frames[this.frame].outer;
        if (lines) {
          lines.geometry.computeBoundingBox();
          this.highlight.box.copy(lines.geometry.boundingBox);
          this.highlight.visible = true;
          this.frameCamera(lines.geometry.boundingBox.clone());
        }
        const box = $('pick');
        box.textContent = '';
        const r = probe.record;
        box.appendChild(text('h3', r.path));
        box.appendChild(text('div', `probe · importance ${r.importance ?? '–'} · blend distance ${r.blendDistance === null ? '–' : fmt(r.blendDistance)} · ${r.shape} · volume ${r.volume === null ? '–' : fmt(r.volume)} · rule ${this.meta.options.rule}`, 'muted'));
        const reason = r.frames[this.frame].reason;
        if (reason) box.appendChild(text('div', reason));
        this.render();
        return true;
      }
      const box = $('pick');
      box.textContent = '';
      box.appendChild(text('h3', path));
      const skipped = this.meta.skipped.find((s) => s.path === path);
      box.appendChild(text('div', skipped ? `not drawn: ${skipped.reason}` : 'not drawn on this page (not a bound prim or a probe)', 'muted'));
      return false;
    }

    // -- events ----------------------------------------------------------------------------

    bindEvents() {
      window.addEventListener('resize', () => { this.resize(); this.render(); });
      $('mode').addEventListener('change', (e) => this.setMode(e.target.value));
      $('probe-choice').addEventListener('change', (e) => this.setMode('weight', Number(e.target.value)));
      $('time').addEventListener('input', (e) => this.setFrame(Number(e.target.value)));
      $('cull').addEventListener('change', (e) => {
        this.setCulling(e.target.checked);
        $('cull-note').hidden = !e.target.checked || !hook.hiddenBackFaces.length;
        this.render();
      });
      $('shade').addEventListener('change', (e) => { this.setShading(e.target.checked); this.setFrame(this.frame); });
      for (const id of ['show-volumes', 'show-inner', 'show-labels']) $(id).addEventListener('change', () => { this.updateProbes(); this.render(); });
      let down = null;
      this.canvas.addEventListener('pointerdown', (e) => { down = e.button === 0 ? [e.clientX, e.clientY] : null; });
      this.canvas.addEventListener('pointerup', (e) => {
        if (down && Math.hypot(e.clientX - down[0], e.clientY - down[1]) < 5) this.pick(e.clientX, e.clientY);
        down = null;
      });
    }

    setMode(mode, probe) {
      this.mode = mode;
      if (probe !== undefined && probe >= 0) this.probe = probe;
      $('mode').value = mode;
      $('probe-choice').value = String(this.probe);
      this.buildLegend();
      for (const prim of this.prims) this.colourPrim(prim, this.frame);
      this.render();
    }

    // -- the test hook ---------------------------------------------------------------------

    installHook() {
      const THREE = this.THREE;
      Object.assign(hook, {
        meta: this.meta,
        // Screen position (CSS pixels) of a world point, and whether it is the first
        // surface seen along the ray (not hidden by another surface).
        project: (point) => {
          const rect = this.canvas.getBoundingClientRect();
          const p = new THREE.Vector3(...point).project(this.camera);
          const x = rect.left + ((p.x + 1) / 2) * rect.width, y = rect.top + ((1 - p.y) / 2) * rect.height;
          const inside = p.z > -1 && p.z < 1 && x >= rect.left && x < rect.right && y >= rect.top && y < rect.bottom;
          let visible = false;
          if (inside) {
            const hit = this.hitAt(x, y);
            const distance = this.camera.position.distanceTo(new THREE.Vector3(...point));
            visible = !!hit && Math.abs(hit.distance - distance) <= 1e-4 * (this.sceneSize || 1) + 1e-6 * distance;
          }
          return { x, y, visible, inside };
        },
        legend: () => ({ mode: this.mode, probe: this.meta.probes[this.probe] ? this.meta.probes[this.probe].path : null,
          entries: this.legendEntries(), ramp: RAMP_STOPS }),
        setMode: (mode, probePath) => this.setMode(mode, probePath ? this.meta.probes.findIndex((p) => p.path === probePath) : undefined),
        setFrame: (f) => this.setFrame(f),
        frame: () => this.frame,
        showGuides: (on) => {
          $('show-volumes').checked = on; $('show-labels').checked = on;
          this.marker.visible = on && !!this.selected; this.highlight.visible = false;
          this.updateProbes(); this.render();
        },
        selection: () => this.selection(),
        pick: (x, y) => this.pick(x, y),
        select: (path) => this.selectPath(path),
        hitPrim: (x, y) => { const hit = this.hitAt(x, y); return hit ? this.prims[hit.object.userData.prim].record.path : null; },
        prims: () => this.prims.map((p) => ({ path: p.record.path, kind: p.record.kind, textured: !!p.texture,
          mapped: !!p.material.map, visible: p.mesh.visible, vertices: p.record.frames[this.frame] ? p.record.frames[this.frame].vertices : 0,
          triangles: p.record.frames[this.frame] ? p.record.frames[this.frame].triangles : 0 })),
        textureValue: (path, u, v) => {
          const prim = this.prims.find((p) => p.record.path === path);
          return prim && prim.texture ? this.texelAt(prim, u, v) : null;
        },
        render: () => this.render(),
        resetCamera: () => { this.frameCamera(); this.render(); },
      });
    }
  }

  function text(tag, content, className) {
    const element = document.createElement(tag);
    element.textContent = String(content);
    if (className) element.className = className;
    return element;
  }

  function linkButton(label, action) {
    const button = document.createElement('button');
    button.className = 'link';
    button.type = 'button';
    button.textContent = label;
    button.addEventListener('click', action);
    return button;
  }

  function fmt(x) {
    if (x === null || x === undefined) return '–';
    return Number.isInteger(x) ? String(x) : Number(x.toPrecision(4)).toString();
  }
})();
