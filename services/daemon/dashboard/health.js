// The cache and health panel: what /metrics and /healthz report.

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

export function bytes(n) {
  if (!Number.isFinite(n)) return '–';
  const units = ['B', 'KiB', 'MiB', 'GiB', 'TiB'];
  let i = 0;
  while (n >= 1024 && i < units.length - 1) {
    n /= 1024;
    i++;
  }
  return `${n.toFixed(i ? 1 : 0)} ${units[i]}`;
}

const plural = (n, one, many) => `${n} ${n === 1 ? one : many}`;
const one = (m, name) => (m[name] && m[name].length ? m[name][0].value : NaN);

export function renderHealth(root, m, health, since) {
  const hits = one(m, 'kiln_cache_hits_total');
  const misses = one(m, 'kiln_cache_misses_total');
  const rate = hits + misses > 0 ? `${((100 * hits) / (hits + misses)).toFixed(1)} %` : '–';
  const tiles = [
    ['status', health ? health.status : '–'],
    ['store size', bytes(one(m, 'kiln_cache_bytes'))],
    ['uncompressed', bytes(one(m, 'kiln_cache_uncompressed_bytes'))],
    ['blobs', String(one(m, 'kiln_cache_blobs'))],
    ['hit rate', rate],
    ['hits / misses', `${hits} / ${misses}`],
    ['evictions', `${one(m, 'kiln_cache_evicted_blobs_total')} blobs, ${bytes(one(m, 'kiln_cache_evicted_bytes_total'))} freed in ${plural(one(m, 'kiln_cache_evictions_total'), 'pass', 'passes')}`],
    ['queue depth', String(one(m, 'kiln_queue_depth'))],
  ];
  const grid = el('div', 'health-grid');
  for (const [k, v] of tiles) {
    const t = el('div', 'tile');
    t.dataset.key = k;
    t.append(el('div', 'k', k), el('div', 'v', v));
    grid.append(t);
  }
  const states = (m.kiln_jobs || []).map((s) => `${s.labels.state} ${s.value}`).join(' · ');
  const executed = (m.kiln_jobs_executed_total || [])
    .map((s) => `${s.labels.kind} ${s.value}`).join(' · ');
  root.replaceChildren(
    grid,
    el('div', 'muted small', `jobs: ${states || '–'}`),
    el('div', 'muted small', `executed by kind: ${executed || 'none yet'}`),
    el('div', 'muted small', `updated ${new Date(since).toLocaleTimeString([], { hour12: false })}`),
  );
}
