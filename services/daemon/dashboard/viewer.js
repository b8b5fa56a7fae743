// The HDR lightmap viewer: one page's layer tone-mapped into a texel-sized image, drawn with
// nearest-texel sampling at any zoom, with overlays for seam texels, seam error at each stage,
// BC6H error and sampling. Pixels
// come from GET /v1/pixels/{blake3} (half floats, immutable by digest).
import * as api from './api.js';
import { HALF, toneMapper, unitCode, heat, seamHeat, SEAM_RAMP, RAMP_CSS } from './tonemap.js';

/** Image layers the viewer knows how to show, in menu order, with their labels. */
const KNOWN = [
  ['irradiance', 'irradiance at the normal (E_N)'],
  ['ambient', 'ambient'],
  ['directional', 'directional'],
  ['direction', 'direction (xyz as rgb)'],
  ['coverage', 'coverage'],
  ['ambient_bc6h_exr', 'ambient, BC6H as the GPU decodes it'],
  ['directional_bc6h_exr', 'directional, BC6H as the GPU decodes it'],
  ['sh', 'SH L0 band (mean irradiance)'],
  ['frame', 'normal (xyz as rgb)'],
];

/** Overlays: id, label, the layers they need, how to compute per-texel values. */
const OVERLAYS = [
  // From the `seam_error` layer: each seam texel's worst stitching-point error at one stage,
  // of the directional layer when a directional layer is shown and of ambient otherwise. One
  // fixed log ramp for every stage, so toggling between them compares them.
  {
    id: 'seam_error_projected', label: 'seam error before stitching', needs: ['seam_error'],
    stage: 'projected',
  },
  {
    id: 'seam_error_stitched', label: 'seam error after stitching', needs: ['seam_error'],
    stage: 'stitched',
  },
  {
    id: 'seam_error_compressed', label: 'seam error after BC6H', needs: ['seam_error'],
    stage: 'compressed',
  },
  {
    id: 'seam_error_restitched', label: 'seam error after re-stitching', needs: ['seam_error'],
    stage: 'restitched',
  },
  { id: 'seams', label: 'seam texels', needs: ['seam_texels'] },
  { id: 'bc6h_ambient', label: 'BC6H error, ambient', needs: ['ambient', 'ambient_bc6h_exr'] },
  {
    id: 'bc6h_directional', label: 'BC6H error, directional',
    needs: ['directional', 'directional_bc6h_exr'],
  },
  // From the bake's `samples` layer: where adaptive sampling spent its rays, and how far each
  // texel's E_N is from converged (its standard error over the estimate, before the filter).
  { id: 'samples', label: 'samples per texel', needs: ['samples'], channel: 'samples' },
  {
    id: 'relative_error', label: 'relative standard error of E_N', needs: ['samples'],
    channel: 'relative_error',
  },
];

const SH_L0 = Math.PI * 0.28209479177387814;

function channelIndex(px, names) {
  return names.map((n) => px.channels.indexOf(n));
}

export class Viewer {
  constructor(root, { onTexel, onStatus }) {
    this.root = root;
    this.onTexel = onTexel;
    this.onStatus = onStatus || (() => {});
    this.canvas = root.querySelector('canvas.view');
    this.ctx = this.canvas.getContext('2d', { willReadFrequently: true });
    this.base = document.createElement('canvas');
    this.over = document.createElement('canvas');
    this.ui = {
      page: root.querySelector('#page-select'),
      layer: root.querySelector('#layer-select'),
      exposure: root.querySelector('#exposure'),
      exposureOut: root.querySelector('#exposure-out'),
      tonemap: root.querySelector('#tonemap'),
      overlays: root.querySelector('#overlays'),
      readout: root.querySelector('#readout'),
      legend: root.querySelector('#legend'),
      fit: root.querySelector('#fit'),
      empty: root.querySelector('.viewer-empty'),
    };
    this.level = null;
    this.manifest = null;
    this.pageIndex = 0;
    this.layerName = 'irradiance';
    this.active = new Set();
    this.view = { scale: 1, ox: 0, oy: 0 };
    this.fitted = false; // the view follows the window until the user zooms or pans
    this.selected = null;
    this.generation = 0;
    this.bind();
    new ResizeObserver(() => this.resize()).observe(this.canvas.parentElement);
  }

  bind() {
    const ui = this.ui;
    ui.page.addEventListener('change', () => {
      this.pageIndex = Number(ui.page.value);
      this.fitted = false;
      this.selected = null;
      this.load();
    });
    ui.layer.addEventListener('change', () => {
      this.layerName = ui.layer.value;
      this.load();
    });
    ui.exposure.addEventListener('input', () => {
      ui.exposureOut.textContent = `${Number(ui.exposure.value).toFixed(1)} EV`;
      this.render();
    });
    ui.tonemap.addEventListener('change', () => this.render());
    ui.fit.addEventListener('click', () => this.fit());
    const c = this.canvas;
    let drag = null;
    c.addEventListener('pointerdown', (e) => {
      drag = { x: e.clientX, y: e.clientY, ox: this.view.ox, oy: this.view.oy, moved: false };
      c.setPointerCapture(e.pointerId);
    });
    c.addEventListener('pointermove', (e) => {
      if (drag) {
        const dx = e.clientX - drag.x;
        const dy = e.clientY - drag.y;
        if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
        if (drag.moved) {
          this.fitted = 'user';
          this.view.ox = drag.ox + dx;
          this.view.oy = drag.oy + dy;
          this.draw();
        }
      }
      this.hover(e);
    });
    c.addEventListener('pointerup', (e) => {
      const wasClick = drag && !drag.moved;
      drag = null;
      if (wasClick) this.click(e);
    });
    c.addEventListener('wheel', (e) => {
      e.preventDefault();
      const r = c.getBoundingClientRect();
      this.zoomAt(e.clientX - r.left, e.clientY - r.top, e.deltaY < 0 ? 1.25 : 0.8);
    }, { passive: false });
    c.addEventListener('keydown', (e) => {
      if (e.key === 'f') this.fit();
      if (e.key === '+' || e.key === '=') this.zoomAt(c.clientWidth / 2, c.clientHeight / 2, 1.25);
      if (e.key === '-') this.zoomAt(c.clientWidth / 2, c.clientHeight / 2, 0.8);
    });
  }

  /** The page entry being shown. */
  get page() {
    return this.manifest && this.manifest.lightmaps[this.pageIndex];
  }

  /** Shows `manifest` of level `id` (a new manifest keeps page, layer, view and overlays). */
  show(id, manifest, digest) {
    const sameLevel = this.level === id;
    this.level = id;
    this.manifest = manifest;
    this.digest = digest;
    if (!sameLevel) {
      this.pageIndex = 0;
      this.fitted = false;
      this.selected = null;
    }
    if (this.pageIndex >= manifest.lightmaps.length) this.pageIndex = 0;
    const ui = this.ui;
    ui.page.replaceChildren(...manifest.lightmaps.map((p, i) => {
      const o = new Option(`${p.id}  ${p.width}×${p.height}`, String(i));
      o.selected = i === this.pageIndex;
      return o;
    }));
    this.load();
  }

  clear(message) {
    this.level = null;
    this.manifest = null;
    this.ui.empty.textContent = message;
    this.ui.empty.hidden = false;
    this.ctx.clearRect(0, 0, this.canvas.width, this.canvas.height);
  }

  /** Fetches the layer, the coverage and every active overlay's inputs, then renders. */
  async load() {
    const page = this.page;
    if (!page) return;
    const gen = ++this.generation;
    const ui = this.ui;
    const layers = page.layers;
    const images = KNOWN.filter(([n]) => layers[n]).concat(
      Object.keys(layers)
        .filter((n) => layers[n].file.endsWith('.exr') && !KNOWN.some(([k]) => k === n))
        .map((n) => [n, n]),
    );
    if (!layers[this.layerName]) this.layerName = images.length ? images[0][0] : null;
    ui.layer.replaceChildren(...images.map(([n, label]) => {
      const o = new Option(label, n);
      o.selected = n === this.layerName;
      return o;
    }));
    ui.overlays.replaceChildren(...OVERLAYS.map((o) => {
      const available = o.needs.every((n) => layers[n]);
      const label = document.createElement('label');
      label.className = available ? 'overlay' : 'overlay unavailable';
      label.title = available ? '' : `needs the ${o.needs.join(' and ')} layers`;
      const box = document.createElement('input');
      box.type = 'checkbox';
      box.dataset.overlay = o.id;
      box.disabled = !available;
      box.checked = available && this.active.has(o.id);
      box.addEventListener('change', () => {
        if (box.checked) this.active.add(o.id);
        else this.active.delete(o.id);
        this.load();
      });
      label.append(box, ` ${o.label}`);
      return label;
    }));
    if (!this.layerName) {
      this.clear('this page has no image layer');
      return;
    }
    const wanted = new Set([this.layerName]);
    if (layers.coverage) wanted.add('coverage');
    for (const o of OVERLAYS) {
      if (this.active.has(o.id) && o.needs.every((n) => layers[n])) o.needs.forEach((n) => wanted.add(n));
    }
    this.onStatus(`loading ${[...wanted].join(', ')}…`);
    const t0 = performance.now();
    let fetched;
    try {
      fetched = Object.fromEntries(await Promise.all(
        [...wanted].map(async (n) => [n, await api.pixels(layers[n].blake3)]),
      ));
    } catch (e) {
      if (gen === this.generation) this.onStatus(`cannot load the layer: ${e.message}`);
      return;
    }
    if (gen !== this.generation) return;
    this.px = fetched;
    this.loadMs = performance.now() - t0;
    ui.empty.hidden = true;
    this.render();
    this.onStatus(`${page.id}: ${this.layerName} (${this.loadMs.toFixed(0)} ms)`);
  }

  /** Tone-maps the layer into `base` and the overlays into `over`, then draws. */
  render() {
    const page = this.page;
    const px = this.px && this.px[this.layerName];
    if (!page || !px) return;
    const { width: w, height: h } = px;
    const n = w * h;
    const exposure = Number(this.ui.exposure.value);
    const op = this.ui.tonemap.value;
    const map = toneMapper(op, exposure);
    const covered = this.coverage(w, h);
    const out = new ImageData(w, h);
    const d = out.data;
    const nc = px.channels.length;
    const hv = px.halves;
    let idx;
    let mode;
    if ((idx = channelIndex(px, ['X', 'Y', 'Z'])).every((i) => i >= 0)) mode = 'unit';
    else if ((idx = channelIndex(px, ['N.X', 'N.Y', 'N.Z'])).every((i) => i >= 0)) mode = 'unit';
    else if ((idx = channelIndex(px, ['R', 'G', 'B'])).every((i) => i >= 0)) mode = 'hdr';
    else if ((idx = channelIndex(px, ['c0.R', 'c0.G', 'c0.B'])).every((i) => i >= 0)) mode = 'sh';
    else {
      idx = [0, 0, 0];
      mode = px.channels.length === 1 && px.channels[0] === 'Y' ? 'mask' : 'hdr';
    }
    for (let t = 0; t < n; t++) {
      const o = t * 4;
      if (covered && !covered[t]) {
        const x = t % w;
        const y = (t / w) | 0;
        const g = ((x >> 1) + (y >> 1)) & 1 ? 34 : 26;
        d[o] = g; d[o + 1] = g; d[o + 2] = g + 4; d[o + 3] = 255;
        continue;
      }
      for (let c = 0; c < 3; c++) {
        const v = HALF[hv[t * nc + idx[c]]];
        let code;
        if (mode === 'unit') code = unitCode(v);
        else if (mode === 'mask') code = Math.floor(255 * Math.min(1, Math.max(0, v || 0)) + 0.5);
        else if (mode === 'sh') code = map(v * SH_L0);
        else code = map(v);
        d[o + c] = code;
      }
      d[o + 3] = 255;
    }
    this.base.width = w;
    this.base.height = h;
    this.base.getContext('2d').putImageData(out, 0, 0);
    this.renderOverlays(w, h, covered);
    if (!this.fitted) this.fit();
    else this.draw();
    this.root.dataset.rendered = `${this.digest}:${page.id}:${this.layerName}:${op}:${exposure}`;
  }

  /** Per texel, whether it is covered (from the coverage layer, else the layer's A), or null. */
  coverage(w, h) {
    const src = (this.px.coverage && ['Y', this.px.coverage]) || (this.px[this.layerName].channels.includes('A') && ['A', this.px[this.layerName]]);
    if (!src) return null;
    const [name, px] = src;
    if (px.width !== w || px.height !== h) return null;
    const k = px.channels.indexOf(name);
    const nc = px.channels.length;
    const out = new Uint8Array(w * h);
    for (let t = 0; t < w * h; t++) out[t] = HALF[px.halves[t * nc + k]] > 0.5 ? 1 : 0;
    return out;
  }

  renderOverlays(w, h, covered) {
    const ctx = this.over.getContext('2d');
    this.over.width = w;
    this.over.height = h;
    const img = new ImageData(w, h);
    const d = img.data;
    const legends = [];
    const layers = this.px;
    for (const o of OVERLAYS) {
      if (!this.active.has(o.id) || !o.needs.every((n) => layers[n])) continue;
      if (o.id === 'seams') {
        const s = layers.seam_texels;
        let count = 0;
        for (let t = 0; t < w * h && t < s.halves.length; t++) {
          if (HALF[s.halves[t]] > 0) {
            d.set([255, 0, 200, 210], t * 4);
            count++;
          }
        }
        legends.push({ swatch: 'rgb(255, 0, 200)', text: `seam texels: ${count}` });
        continue;
      }
      if (o.stage) {
        const s = layers.seam_error;
        const layer = this.layerName.startsWith('directional') ? 'directional' : 'ambient';
        const k = s.channels.indexOf(`${layer}.${o.stage}`);
        if (k < 0 || s.width !== w || s.height !== h) {
          legends.push({ text: `${o.label}: not measured on this level` });
          continue;
        }
        const nc = s.channels.length;
        let count = 0;
        let sum = 0;
        let top = 0;
        for (let t = 0; t < w * h; t++) {
          const v = HALF[s.halves[t * nc + k]];
          if (!(v > 0) || d[t * 4 + 3]) continue;
          const [r, g, bl] = heat(seamHeat(v));
          d.set([r, g, bl, 255], t * 4); // opaque: seams are thin lines
          count++;
          sum += v * v;
          top = Math.max(top, v);
        }
        const rms = count ? Math.sqrt(sum / count) : 0;
        legends.push({
          ramp: true,
          text: `${o.label} (${layer}): RMS ${rms.toExponential(2)}, max ${top.toExponential(2)} `
            + `over ${count} seam texels; log ramp ${100 * SEAM_RAMP[0]}% to ${100 * SEAM_RAMP[1]}%`,
        });
        continue;
      }
      if (o.channel) {
        const s = layers.samples;
        const k = s.channels.indexOf(o.channel);
        if (k < 0 || s.width !== w || s.height !== h) continue;
        const nc = s.channels.length;
        const values = [];
        let top = 0;
        for (let t = 0; t < w * h; t++) {
          if (covered && !covered[t]) continue;
          const v = Math.max(0, HALF[s.halves[t * nc + k]]) || 0;
          values.push(v);
          top = Math.max(top, v);
        }
        const mean = values.length ? values.reduce((a, v) => a + v, 0) / values.length : 0;
        for (let t = 0; t < w * h; t++) {
          if (covered && !covered[t]) continue;
          if (d[t * 4 + 3]) continue;
          const v = Math.max(0, HALF[s.halves[t * nc + k]]) || 0;
          const [r, g, bl] = heat(top > 0 ? v / top : 0);
          d.set([r, g, bl, 215], t * 4);
        }
        const fmt = o.channel === 'samples' ? (v) => v.toFixed(0) : (v) => v.toExponential(2);
        legends.push({ ramp: true, text: `${o.label}: mean ${fmt(mean)}, ramp 0 to ${fmt(top)}` });
        continue;
      }
      const [a, b] = o.needs.map((n) => layers[n]);
      if (a.width !== w || b.width !== w || a.height !== h || b.height !== h) continue;
      const ia = channelIndex(a, ['R', 'G', 'B']);
      const ib = channelIndex(b, ['R', 'G', 'B']);
      if (ia.some((i) => i < 0) || ib.some((i) => i < 0)) continue;
      const err = new Float32Array(w * h);
      const list = [];
      for (let t = 0; t < w * h; t++) {
        if (covered && !covered[t]) continue;
        let sum = 0;
        for (let c = 0; c < 3; c++) {
          const va = Math.max(0, HALF[a.halves[t * a.channels.length + ia[c]]]) || 0;
          const vb = Math.max(0, HALF[b.halves[t * b.channels.length + ib[c]]]) || 0;
          const e = Math.log1p(va) - Math.log1p(vb);
          sum += e * e;
        }
        err[t] = Math.sqrt(sum / 3);
        list.push(err[t]);
      }
      list.sort((x, y) => x - y);
      const top = list.length ? list[Math.min(list.length - 1, Math.floor(list.length * 0.99))] : 0;
      const mean = list.length ? Math.sqrt(list.reduce((s, e) => s + e * e, 0) / list.length) : 0;
      for (let t = 0; t < w * h; t++) {
        if (covered && !covered[t]) continue;
        if (d[t * 4 + 3]) continue; // seams drawn first stay on top
        const [r, g, bl] = heat(top > 0 ? err[t] / top : 0);
        d.set([r, g, bl, 215], t * 4);
      }
      legends.push({
        ramp: true,
        text: `${o.label}: RMSLE ${mean.toExponential(2)}, ramp 0 to ${top.toExponential(2)} (99th percentile)`,
      });
    }
    ctx.putImageData(img, 0, 0);
    this.hasOverlay = legends.length > 0;
    this.ui.legend.replaceChildren(...legends.map((l) => {
      const row = document.createElement('div');
      const sw = document.createElement('span');
      sw.className = l.ramp ? 'swatch ramp' : 'swatch';
      sw.style.background = l.ramp ? RAMP_CSS : l.swatch;
      row.append(sw, l.text);
      return row;
    }));
  }

  resize() {
    const c = this.canvas;
    const dpr = window.devicePixelRatio || 1;
    const r = c.parentElement.getBoundingClientRect();
    c.width = Math.max(1, Math.round(r.width * dpr));
    c.height = Math.max(1, Math.round(r.height * dpr));
    c.style.width = `${r.width}px`;
    c.style.height = `${r.height}px`;
    if (this.fitted === 'user') this.draw();
    else if (this.px) this.fit();
  }

  /** The largest whole zoom (or fraction below 1) that shows the page, centred. */
  fit() {
    if (!this.base.width) return;
    const cw = this.canvas.clientWidth;
    const ch = this.canvas.clientHeight;
    let s = Math.min((cw - 24) / this.base.width, (ch - 24) / this.base.height);
    // Whole texels per pixel where that loses little; any scale draws nearest-texel.
    if (s >= 3) s = Math.floor(s);
    this.view.scale = Math.max(s, 0.05);
    this.view.ox = Math.round((cw - this.base.width * this.view.scale) / 2);
    this.view.oy = Math.round((ch - this.base.height * this.view.scale) / 2);
    this.fitted = true;
    this.draw();
  }

  zoomAt(x, y, f) {
    this.fitted = 'user';
    const v = this.view;
    const s = Math.min(256, Math.max(0.05, v.scale * f));
    v.ox = x - ((x - v.ox) * s) / v.scale;
    v.oy = y - ((y - v.oy) * s) / v.scale;
    v.scale = s;
    this.draw();
  }

  draw() {
    const c = this.canvas;
    const ctx = this.ctx;
    const dpr = window.devicePixelRatio || 1;
    const v = this.view;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = '#0b0d12';
    ctx.fillRect(0, 0, c.width, c.height);
    if (!this.base.width) return;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.imageSmoothingEnabled = false;
    const w = this.base.width * v.scale;
    const h = this.base.height * v.scale;
    ctx.drawImage(this.base, v.ox, v.oy, w, h);
    if (this.hasOverlay) ctx.drawImage(this.over, v.ox, v.oy, w, h);
    ctx.strokeStyle = 'rgba(255,255,255,0.18)';
    ctx.lineWidth = 1;
    ctx.strokeRect(v.ox - 0.5, v.oy - 0.5, w + 1, h + 1);
    if (this.selected) {
      const [x, y] = this.selected;
      ctx.strokeStyle = '#fff';
      ctx.lineWidth = 2;
      const s = Math.max(v.scale, 6);
      ctx.strokeRect(v.ox + (x + 0.5) * v.scale - s / 2 - 1, v.oy + (y + 0.5) * v.scale - s / 2 - 1, s + 2, s + 2);
    }
    // For tools and tests: where texel (0, 0) is and how large a texel is, in CSS pixels.
    c.dataset.view = JSON.stringify({
      scale: v.scale, ox: v.ox, oy: v.oy, dpr, width: this.base.width, height: this.base.height,
    });
  }

  /** The texel under a pointer event, or null. */
  texelAt(e) {
    const r = this.canvas.getBoundingClientRect();
    const x = Math.floor((e.clientX - r.left - this.view.ox) / this.view.scale);
    const y = Math.floor((e.clientY - r.top - this.view.oy) / this.view.scale);
    if (!this.base.width || x < 0 || y < 0 || x >= this.base.width || y >= this.base.height) return null;
    return [x, y];
  }

  hover(e) {
    const t = this.texelAt(e);
    const px = this.px && this.px[this.layerName];
    if (!t || !px) {
      this.ui.readout.textContent = '';
      return;
    }
    const [x, y] = t;
    const nc = px.channels.length;
    const at = (y * px.width + x) * nc;
    const shown = px.channels.slice(0, 4).map((c, i) => `${c} ${fmt(HALF[px.halves[at + i]])}`);
    this.ui.readout.textContent = `(${x}, ${y})  ${shown.join('  ')}${nc > 4 ? '  …' : ''}`;
  }

  click(e) {
    const t = this.texelAt(e);
    if (!t) return;
    this.selected = t;
    this.draw();
    this.onTexel(this.level, this.page.id, t[0], t[1]);
  }
}

export function fmt(v) {
  if (!Number.isFinite(v)) return String(v);
  if (v === 0) return '0';
  const a = Math.abs(v);
  return a >= 1e4 || a < 1e-3 ? v.toExponential(3) : v.toPrecision(4);
}
