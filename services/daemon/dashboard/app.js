// The dashboard's state, derived from /v1/events after one snapshot of /v1/levels and
// /v1/jobs, and the wiring between the panels. No framework: each panel module renders from
// `state` when something it shows changed.
import * as api from './api.js';
import { renderLevels } from './levels.js';
import { renderJobs, currentBake, costsOf } from './jobs.js';
import { Viewer } from './viewer.js';
import { renderTexel, renderTexelLoading, renderTexelError } from './texel.js';
import { renderHealth } from './health.js';

const $ = (sel) => document.querySelector(sel);

const state = {
  levels: new Map(), // id -> LevelSummary
  manifests: new Map(), // id -> {manifest, digest}
  jobs: new Map(), // key -> {info, first, last} (first/last: event ids, 0 from the snapshot)
  published: new Map(), // id -> Date of the last level_published seen
  history: new Map(), // id -> stage costs of the level's previous finished bake
  selected: null,
  lastEventId: 0,
};

const viewer = new Viewer($('#viewer'), {
  onTexel: showTexel,
  onStatus: (s) => { $('#viewer-status').textContent = s; },
});

let scheduled = false;
function rerender() {
  if (scheduled) return;
  scheduled = true;
  requestAnimationFrame(() => {
    scheduled = false;
    renderLevels($('#levels'), state, select);
    renderJobs($('#jobs'), state, state.selected);
    const level = state.levels.get(state.selected);
    $('#selected-name').textContent = level ? level.path : '';
    $('#rebake').disabled = !level;
  });
}

async function loadManifest(id) {
  const level = state.levels.get(id);
  if (!level || !level.manifest_digest) return;
  const have = state.manifests.get(id);
  if (have && have.digest === level.manifest_digest) return;
  try {
    const manifest = await api.manifest(id);
    state.manifests.set(id, { manifest, digest: level.manifest_digest });
    if (id === state.selected) showSelected();
    rerender();
  } catch (e) {
    if (e.status !== 404) console.warn('manifest', id, e.message);
  }
}

function showSelected() {
  const m = state.manifests.get(state.selected);
  if (m) {
    viewer.show(state.selected, m.manifest, m.digest);
    $('#viewer').dataset.manifest = m.digest;
    // A new bake of the level: the selected texel's query answers for the new manifest.
    if (viewer.selected && viewer.page) showTexel(state.selected, viewer.page.id, ...viewer.selected);
  } else {
    viewer.clear('Nothing published for this level yet: the preview appears here when it is baked.');
  }
}

function select(id) {
  if (state.selected === id) return;
  state.selected = id;
  const url = new URL(window.location.href);
  url.hash = encodeURIComponent(id);
  history.replaceState(null, '', url);
  showSelected();
  loadManifest(id);
  rerender();
}

async function showTexel(id, page, x, y) {
  const root = $('#texel');
  renderTexelLoading(root, page, x, y);
  try {
    const t = await api.texel(id, page, x, y);
    const m = state.manifests.get(id);
    renderTexel(root, t, m && m.manifest.lightmaps.find((p) => p.id === page));
  } catch (e) {
    renderTexelError(root, e.message);
  }
}

function upsertJob(info, id) {
  const old = state.jobs.get(info.key);
  // A job's `first` is the event that (re)started it: a key runs again in a later bake.
  const started = old && old.info.state !== 'running' && info.state === 'running';
  const first = !old || started ? (id ?? 0) : old.first;
  state.jobs.set(info.key, { info, first, last: id ?? (old ? old.last : 0) });
  if (info.kind === 'level' && info.state === 'finished') {
    // Keep what this bake cost per stage: the ETA of the next bake starts from it.
    const { stages } = currentBake(state.jobs, info.level);
    const costs = costsOf(stages);
    if (Object.keys(costs).length) state.history.set(info.level, costs);
  }
  if (state.jobs.size > 4000) {
    const done = [...state.jobs.entries()].filter(([, j]) => j.info.state !== 'running').sort((a, b) => a[1].last - b[1].last);
    for (const [k] of done.slice(0, 1000)) state.jobs.delete(k);
  }
}

async function snapshot() {
  const [levels, jobs] = await Promise.all([api.levels(), api.jobs()]);
  for (const l of levels) state.levels.set(l.id, l);
  for (const j of jobs) if (!state.jobs.has(j.key)) state.jobs.set(j.key, { info: j, first: 0, last: 0 });
  if (!state.selected || !state.levels.has(state.selected)) {
    const wanted = decodeURIComponent(window.location.hash.slice(1));
    const first = state.levels.has(wanted) ? wanted : levels.length ? levels[0].id : null;
    if (first) select(first);
  }
  for (const l of levels) loadManifest(l.id);
  rerender();
}

function onEvent(e, id) {
  if (id) state.lastEventId = id;
  switch (e.type) {
    case 'job_started': case 'job_assigned': case 'job_progress': case 'job_finished': case 'job_failed': case 'job_cancelled':
      upsertJob(e.job, id);
      if (e.type !== 'job_progress') healthSoon();
      break;
    case 'level_changed':
      state.levels.set(e.level.id, e.level);
      if (!state.selected) select(e.level.id);
      loadManifest(e.level.id);
      break;
    case 'level_published': {
      const l = state.levels.get(e.level);
      if (l) state.levels.set(e.level, { ...l, manifest_digest: e.manifest_digest, quality: e.quality });
      state.published.set(e.level, new Date());
      loadManifest(e.level);
      break;
    }
    case 'level_removed':
      state.levels.delete(e.level);
      state.manifests.delete(e.level);
      if (state.selected === e.level) {
        state.selected = null;
        viewer.clear('The level was removed.');
      }
      break;
    case 'lagged':
      snapshot();
      break;
    default:
      return;
  }
  rerender();
}

let healthTimer = null;
let healthAt = 0;
async function refreshHealth() {
  healthTimer = null;
  healthAt = Date.now();
  try {
    const [m, h] = await Promise.all([api.metrics(), api.health()]);
    renderHealth($('#health'), m, h, healthAt);
  } catch (e) {
    $('#health').textContent = `metrics unavailable: ${e.message}`;
  }
}
function healthSoon() {
  if (healthTimer) return;
  healthTimer = setTimeout(refreshHealth, Math.max(0, 1500 - (Date.now() - healthAt)));
}

function connection(s) {
  const badge = $('#connection');
  badge.dataset.state = s;
  badge.textContent = s === 'open' ? 'live' : s === 'closed' ? 'disconnected' : 'reconnecting…';
  // After a drop, EventSource resumes with Last-Event-ID; the snapshot covers a daemon restart.
  if (s === 'open' && state.lastEventId) snapshot();
}

// Rebake: the one action. The token is asked for each time (kept in this page only while the
// dialog is open) and sent as a bearer header.
const dialog = $('#token-dialog');
$('#rebake').addEventListener('click', () => {
  if (!state.selected) return;
  $('#token-level').textContent = state.levels.get(state.selected).path;
  $('#token-error').textContent = '';
  $('#token').value = '';
  dialog.showModal();
  $('#token').focus();
});
$('#token-cancel').addEventListener('click', () => dialog.close());
async function sendRebake() {
  const id = state.selected;
  const token = $('#token').value.trim();
  $('#token-send').disabled = true;
  try {
    const r = await api.rebake(id, token, { force: $('#token-force').checked });
    dialog.close();
    $('#action-status').textContent = `rebake of ${r.level} scheduled (${r.qualities.join(' then ')})`;
  } catch (e) {
    $('#token-error').textContent = e.status === 401 ? 'The daemon refused this token.' : e.message;
  } finally {
    $('#token-send').disabled = false;
    $('#token').value = '';
  }
}
$('#token-send').addEventListener('click', sendRebake);
$('#token').addEventListener('keydown', (e) => {
  if (e.key === 'Enter') sendRebake();
});

api.events(onEvent, connection);
snapshot().catch((e) => {
  $('#levels').textContent = `cannot reach the daemon: ${e.message}`;
});
refreshHealth();
setInterval(refreshHealth, 10000);
