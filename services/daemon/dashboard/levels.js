// The level list: status, quality, last bake time, cache hits, errors. One card per level.

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

export function seconds(s) {
  if (!Number.isFinite(s)) return '–';
  if (s < 1) return `${(s * 1000).toFixed(0)} ms`;
  if (s < 90) return `${s.toFixed(1)} s`;
  if (s < 600) return `${s.toFixed(0)} s`;
  return `${Math.floor(s / 60)} min ${Math.round(s % 60)} s`;
}

/** The published bake's run time: `total` from `kiln bake`, `run` from the daemon. */
function bakeSeconds(manifest) {
  const t = manifest.timings || {};
  return t.total ?? t.run ?? NaN;
}

/**
 * Renders `state.levels` into `root`; `onSelect(id)` when a card is chosen.
 * state: {levels: Map, manifests: Map, jobs: Map, selected, published: Map id -> Date}
 */
export function renderLevels(root, state, onSelect) {
  const cards = [];
  for (const [id, level] of state.levels) {
    const card = el('button', `level${id === state.selected ? ' selected' : ''}`);
    card.type = 'button';
    card.dataset.level = id;
    card.dataset.status = level.status;
    card.addEventListener('click', () => onSelect(id));
    const top = el('div', 'level-top');
    top.append(el('span', 'level-name', level.path), el('span', `badge ${level.status}`, level.status));
    const meta = el('div', 'level-meta');
    const m = state.manifests.get(id);
    const jobs = [...state.jobs.values()].filter((j) => j.info.level === id && j.info.kind !== 'level');
    const finished = jobs.filter((j) => j.info.state === 'finished');
    const hits = finished.filter((j) => j.info.cache_hit).length;
    const parts = [
      ['quality', level.quality || 'none'],
      ['last bake', m ? seconds(bakeSeconds(m.manifest)) : '–'],
      ['published', state.published.get(id) ? state.published.get(id).toLocaleTimeString([], { hour12: false }) : (m ? 'before' : '–')],
      ['cache hits', finished.length ? `${hits} of ${finished.length}` : '–'],
    ];
    for (const [k, v] of parts) {
      const item = el('span', 'kv');
      item.dataset.key = k;
      item.append(el('span', 'k', k), el('span', 'v', v));
      meta.append(item);
    }
    card.append(top, meta);
    if (level.error) card.append(el('div', 'level-error', level.error));
    cards.push(card);
  }
  if (!cards.length) cards.push(el('p', 'muted', 'No levels found in the project yet.'));
  root.replaceChildren(...cards);
}
