// The job graph of the selected level as it runs: stages in pipeline order, tiles per page,
// per-job time, failures with their message, progress and an ETA from measured job costs
// (JobInfo.elapsed_s of this bake's finished jobs, and of the level's previous bake for the
// stages not reached yet).
import { seconds } from './levels.js';

/** Pipeline stages in the order they run (`level` is the daemon's whole-level bake). */
const STAGES = ['import', 'layout', 'raster', 'seams', 'node_mesh', 'bake_tile', 'bake', 'project',
  'stitch', 'compress', 'restitch', 'package', 'occlusion_table', 'occlusion_volume', 'grade'];

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

const TILE = /^(.*) tile (\d+)\/(\d+)$/;

/**
 * The jobs of level `id`'s latest bake: its `level` job (the daemon's) and the pipeline jobs
 * reported since it started (events carry increasing ids; a snapshot from /v1/jobs has none, and
 * then every job of the level counts).
 */
export function currentBake(jobs, id) {
  const mine = [...jobs.values()].filter((j) => j.info.level === id);
  // Oldest first; jobs known only from the snapshot (first = 0) by state, then quality.
  const rank = (j) => (j.info.state === 'running' ? 2 : j.info.state === 'queued' ? 3 : 1) * 10
    + (/\(final\)$/.test(j.info.label) ? 1 : 0);
  const bakes = mine.filter((j) => j.info.kind === 'level')
    .sort((a, b) => a.first - b.first || (a.first === 0 && b.first === 0 ? rank(a) - rank(b) : 0));
  const running = bakes.filter((j) => j.info.state === 'running');
  const bake = running.length ? running[running.length - 1] : bakes[bakes.length - 1];
  const since = bake ? bake.first : 0;
  const stages = mine.filter((j) => j.info.kind !== 'level' && j.last >= since);
  return { bake, bakes, stages };
}

/** Progress in [0, 1] and the seconds left, from measured costs; null when nothing is known. */
export function estimate(stages, history) {
  const by = (k) => stages.filter((j) => j.info.kind === k);
  const measured = (list) => list.filter((j) => j.info.state === 'finished' && !j.info.cache_hit && j.info.elapsed_s > 0);
  const tiles = by('bake_tile');
  let totalTiles = 0;
  const pages = new Map();
  for (const j of tiles) {
    const m = TILE.exec(j.info.label);
    if (m) pages.set(m[1], Number(m[3]));
  }
  for (const n of pages.values()) totalTiles += n;
  const done = measured(tiles);
  const costs = done.map((j) => j.info.elapsed_s);
  const tileCost = costs.length
    ? costs.reduce((a, b) => a + b, 0) / costs.length
    : history.bake_tile_mean;
  const running = tiles.filter((j) => j.info.state === 'running');
  const finishedCount = tiles.filter((j) => j.info.state === 'finished').length;
  let remaining = 0;
  let spent = stages.filter((j) => j.info.state === 'finished').reduce((s, j) => s + (j.info.elapsed_s || 0), 0);
  if (tileCost > 0 && totalTiles) {
    const unstarted = Math.max(0, totalTiles - finishedCount - running.length);
    const inflight = running.reduce((s, j) => s + Math.max(0.05 * tileCost, tileCost - (j.info.elapsed_s || 0)), 0);
    spent += running.reduce((s, j) => s + (j.info.elapsed_s || 0), 0);
    remaining += (unstarted * tileCost + inflight) / Math.max(1, running.length);
  }
  // Stages after the tiles that this bake has not finished: their cost in the previous bake.
  const after = STAGES.slice(STAGES.indexOf('bake'));
  for (const k of after) {
    const list = by(k);
    const finished = list.length && list.every((j) => j.info.state === 'finished');
    if (!finished && history[k] > 0) remaining += history[k];
  }
  if (!(spent + remaining > 0)) return null;
  return { progress: spent / (spent + remaining), eta: remaining };
}

/** What the previous finished bake of a level cost per stage (sum of elapsed_s), by kind. */
export function costsOf(stages) {
  const out = {};
  const tiles = [];
  for (const j of stages) {
    if (j.info.state !== 'finished' || j.info.cache_hit || !(j.info.elapsed_s > 0)) continue;
    out[j.info.kind] = (out[j.info.kind] || 0) + j.info.elapsed_s;
    if (j.info.kind === 'bake_tile') tiles.push(j.info.elapsed_s);
  }
  if (tiles.length) out.bake_tile_mean = tiles.reduce((a, b) => a + b, 0) / tiles.length;
  return out;
}

export function renderJobs(root, state, id) {
  if (!id) {
    root.replaceChildren(el('p', 'muted', 'Select a level.'));
    return;
  }
  const { bake, bakes, stages } = currentBake(state.jobs, id);
  const parts = [];
  const head = el('div', 'bake-head');
  if (bake) {
    const i = bake.info;
    head.append(el('strong', null, i.label), el('span', `badge ${i.state}`, i.state));
    root.dataset.bake = i.state;
  } else {
    head.append(el('span', 'muted', 'no bake seen since the daemon started'));
    root.dataset.bake = 'none';
  }
  parts.push(head);
  if (bake && bake.info.state === 'running') {
    const est = estimate(stages, state.history.get(id) || {});
    const bar = el('div', 'progress');
    const fill = el('div', 'fill');
    fill.style.width = `${est ? (100 * est.progress).toFixed(1) : 0}%`;
    bar.append(fill);
    parts.push(bar, el('div', 'eta', est
      ? `${(100 * est.progress).toFixed(0)} %, about ${seconds(est.eta)} left (from measured job costs)`
      : 'measuring job costs…'));
  }
  const runs = el('div', 'runs');
  for (const b of bakes.slice(-4)) {
    const r = el('span', `run ${b.info.state}`, `${b.info.label.replace(/^bake \S+ /, '')} ${b.info.state}${b.info.elapsed_s ? ` ${seconds(b.info.elapsed_s)}` : ''}`);
    runs.append(r);
  }
  if (bakes.length) parts.push(runs);
  const table = el('div', 'stages');
  // Known stages in pipeline order, then any kind this page does not know yet.
  const kinds = STAGES.concat([...new Set(stages.map((j) => j.info.kind))].filter((k) => !STAGES.includes(k)).sort());
  for (const k of kinds) {
    const list = stages.filter((j) => j.info.kind === k);
    if (!list.length) continue;
    const row = el('div', 'stage-row');
    row.dataset.kind = k;
    const fin = list.filter((j) => j.info.state === 'finished');
    const hits = fin.filter((j) => j.info.cache_hit).length;
    const failed = list.filter((j) => j.info.state === 'failed').length;
    const time = list.reduce((s, j) => s + (j.info.elapsed_s || 0), 0);
    const cells = el('div', 'cells');
    for (const j of list.sort((a, b) => a.info.label.localeCompare(b.info.label, undefined, { numeric: true }))) {
      const c = el('span', `cell ${j.info.state}${j.info.cache_hit ? ' hit' : ''}`);
      c.title = `${j.info.label}: ${j.info.state}${j.info.cache_hit ? ' (cache hit)' : ''}${j.info.elapsed_s ? `, ${seconds(j.info.elapsed_s)}` : ''}${j.info.worker ? `, on ${j.info.worker}` : ''}`;
      cells.append(c);
    }
    row.append(
      el('span', 'stage-kind', k.replace('_', ' ')),
      cells,
      el('span', 'stage-count', `${fin.length}/${list.length}${hits ? `, ${hits} cached` : ''}${failed ? `, ${failed} failed` : ''}`),
      el('span', 'stage-time', time ? seconds(time) : ''),
    );
    table.append(row);
  }
  parts.push(table);
  const failures = stages.filter((j) => j.info.state === 'failed' && j.info.error);
  if (bake && bake.info.error) failures.unshift(bake);
  for (const f of failures) {
    const e = el('div', 'failure');
    e.append(el('strong', null, f.info.label), el('div', null, f.info.error));
    parts.push(e);
  }
  root.replaceChildren(...parts);
}
