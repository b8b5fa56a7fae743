// The texel panel: what GET /v1/levels/{id}/texel answers for the clicked texel.
import { fmt } from './viewer.js';

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

const ORDER = ['irradiance', 'ambient', 'directional', 'direction', 'coverage',
  'ambient_bc6h_exr', 'directional_bc6h_exr', 'sh'];

/** Channels in reading order: R G B A, X Y Z, then SH coefficients c0 .. c8 by band. */
const CHANNEL = ['R', 'G', 'B', 'A', 'X', 'Y', 'Z'];
function channelRank(c) {
  const i = CHANNEL.indexOf(c);
  if (i >= 0) return [0, i];
  const m = /^c(\d+)\.([RGB])$/.exec(c);
  if (m) return [1, Number(m[1]) * 3 + 'RGB'.indexOf(m[2])];
  return [2, 0];
}
function byChannel(a, b) {
  const [x, y] = [channelRank(a), channelRank(b)];
  return x[0] - y[0] || x[1] - y[1] || a.localeCompare(b);
}

export function renderTexelLoading(root, page, x, y) {
  root.dataset.state = 'loading';
  root.replaceChildren(el('p', 'muted', `texel (${x}, ${y}) of ${page}…`));
}

export function renderTexelError(root, message) {
  root.dataset.state = 'error';
  root.replaceChildren(el('p', 'error', message));
}

/** `t` is the texel query's JSON; `page` the manifest's page entry (for the uv). */
export function renderTexel(root, t, page) {
  root.dataset.state = 'ready';
  root.dataset.texel = `${t.lightmap}:${t.x}:${t.y}`;
  const head = el('div', 'texel-head');
  head.append(el('strong', null, `texel (${t.x}, ${t.y})`), el('span', 'muted', ` page ${t.lightmap}`));
  const parts = [head];
  if (page) {
    const u = (t.x + 0.5) / page.width;
    const v = (t.y + 0.5) / page.height;
    parts.push(el('div', 'muted', `uv centre (${u.toFixed(5)}, ${v.toFixed(5)})`));
  }
  const vec = (v) => (v ? `(${v.map((c) => fmt(c)).join(', ')})` : 'not published');
  parts.push(el('div', 'texel-position muted', `position ${vec(t.position)}, normal ${vec(t.normal)}`));
  const seam = el('div', 'texel-seam');
  if (t.seam) {
    seam.textContent = t.seam.member
      ? `on a seam: ${t.seam.stitching_points} stitching point(s) read it`
      : 'not on a seam';
    if (t.seam.member && t.seam.error) {
      // The worst of its points' seam errors at each stage (the seam error overlays' values).
      const e = t.seam.error;
      const stages = ['projected', 'stitched', 'compressed', 'restitched'];
      for (const layer of ['ambient', 'directional']) {
        const vals = stages.filter((s) => e[`${layer}.${s}`] !== undefined)
          .map((s) => `${s} ${Number(e[`${layer}.${s}`]).toExponential(2)}`);
        if (!vals.length) continue;
        const row = el('div', 'texel-seam-error');
        row.dataset.layer = layer;
        row.textContent = `seam error, ${layer}: ${vals.join(' → ')}`;
        seam.append(row);
      }
    }
    seam.dataset.member = String(t.seam.member);
  } else {
    seam.textContent = 'seam membership not published';
  }
  parts.push(seam);
  const samples = t.samples || {};
  const own = samples.texel != null
    ? `this texel ${fmt(samples.texel)} (relative standard error of E_N ${fmt(samples.relative_error)}), `
    : '';
  parts.push(el('div', 'texel-samples muted',
    `samples: ${own}page mean ${samples.page_mean != null ? fmt(samples.page_mean) : '–'}, page max ${samples.page_max != null ? fmt(samples.page_max) : '–'}`));
  const stages = t.stages || {};
  const names = Object.keys(stages).sort((a, b) => {
    const ia = ORDER.indexOf(a);
    const ib = ORDER.indexOf(b);
    return (ia < 0 ? 99 : ia) - (ib < 0 ? 99 : ib) || a.localeCompare(b);
  });
  for (const name of names) {
    const values = stages[name];
    const box = el('div', 'stage');
    box.append(el('div', 'stage-name', name));
    const grid = el('div', 'stage-values');
    const channels = Object.keys(values).sort(byChannel);
    const shown = name === 'sh' ? channels.slice(0, 9) : channels;
    for (const c of shown) {
      const cell = el('span', 'cv');
      cell.dataset.key = `${name}.${c}`;
      cell.dataset.value = String(values[c]);
      cell.append(el('span', 'k', c), el('span', 'v', fmt(values[c])));
      grid.append(cell);
    }
    if (shown.length < channels.length) grid.append(el('span', 'muted', `+${channels.length - shown.length} more`));
    box.append(grid);
    parts.push(box);
  }
  root.replaceChildren(...parts);
}
