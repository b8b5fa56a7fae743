// The daemon's HTTP API as the dashboard uses it: the one module that knows the routes of
// proto/openapi.yaml. Every function returns parsed data or throws an Error whose message is
// the daemon's ApiError message.

/** @param {Response} r */
async function failure(r) {
  let message = `${r.status} ${r.statusText}`;
  try {
    const body = await r.json();
    if (body && body.error) message = `${body.error.code}: ${body.error.message}`;
  } catch (_) {
    // Not JSON: keep the status line.
  }
  const e = new Error(message);
  e.status = r.status;
  return e;
}

async function getJson(path) {
  const r = await fetch(path, { headers: { Accept: 'application/json' } });
  if (!r.ok) throw await failure(r);
  return r.json();
}

const enc = encodeURIComponent;

/** GET /v1/levels */
export const levels = () => getJson('/v1/levels').then((b) => b.levels);

/** GET /v1/levels/{id}: the published manifest. */
export const manifest = (id) => getJson(`/v1/levels/${enc(id)}`);

/** GET /v1/jobs */
export const jobs = () => getJson('/v1/jobs').then((b) => b.jobs);

/** GET /healthz */
export const health = () => getJson('/healthz');

/** GET /v1/levels/{id}/texel?lightmap=&x=&y= */
export const texel = (id, lightmap, x, y) =>
  getJson(`/v1/levels/${enc(id)}/texel?lightmap=${enc(lightmap)}&x=${x}&y=${y}`);

/** GET /metrics, parsed: {name: [{labels, value}]}. */
export async function metrics() {
  const r = await fetch('/metrics');
  if (!r.ok) throw await failure(r);
  const out = {};
  for (const line of (await r.text()).split('\n')) {
    if (!line || line.startsWith('#')) continue;
    const m = /^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{(.*)\})?\s+(\S+)$/.exec(line);
    if (!m) continue;
    const labels = {};
    for (const l of (m[3] || '').matchAll(/(\w+)="((?:[^"\\]|\\.)*)"/g)) labels[l[1]] = l[2];
    (out[m[1]] ||= []).push({ labels, value: Number(m[4]) });
  }
  return out;
}

/**
 * GET /v1/pixels/{blake3}: a layer's texels (kiln.pixels/1, proto/src/pixels.rs) as
 * {width, height, channels, halves: Uint16Array}. Immutable by digest: the browser's cache
 * answers repeats, and this module keeps the last few decoded.
 */
const pixelCache = new Map();
export async function pixels(digest) {
  if (pixelCache.has(digest)) return pixelCache.get(digest);
  const promise = (async () => {
    const r = await fetch(`/v1/pixels/${enc(digest)}`);
    if (!r.ok) throw await failure(r);
    return decodePixels(await r.arrayBuffer());
  })();
  pixelCache.set(digest, promise);
  promise.catch(() => pixelCache.delete(digest));
  while (pixelCache.size > 24) pixelCache.delete(pixelCache.keys().next().value);
  return promise;
}

/** Decodes kiln.pixels/1, checking every size against the bytes. */
export function decodePixels(buffer) {
  const view = new DataView(buffer);
  const magic = new TextDecoder().decode(new Uint8Array(buffer, 0, Math.min(8, buffer.byteLength)));
  if (buffer.byteLength < 24 || magic !== 'KILNPIX1') throw new Error('not kiln.pixels/1');
  const width = view.getUint32(8, true);
  const height = view.getUint32(12, true);
  const count = view.getUint32(16, true);
  const offset = view.getUint32(20, true);
  if (!width || !height || !count || count > 64 || offset % 8 || offset > buffer.byteLength) {
    throw new Error('kiln.pixels/1: bad head');
  }
  const names = new TextDecoder().decode(new Uint8Array(buffer, 24, offset - 24));
  const channels = names.split('\0').slice(0, count);
  const samples = width * height * count;
  if (channels.length !== count || buffer.byteLength - offset !== samples * 2) {
    throw new Error('kiln.pixels/1: sizes do not match the body');
  }
  return { width, height, channels, halves: new Uint16Array(buffer, offset, samples) };
}

/**
 * POST /v1/levels/{id}/bake with the token as a bearer header (never in the URL). An empty
 * token sends no Authorization header (a daemon without a token accepts same-origin JSON).
 */
export async function rebake(id, token, body = {}) {
  const headers = { 'Content-Type': 'application/json' };
  if (token) headers.Authorization = `Bearer ${token}`;
  const r = await fetch(`/v1/levels/${enc(id)}/bake`, {
    method: 'POST',
    headers,
    body: JSON.stringify(body),
    credentials: 'omit',
  });
  if (!r.ok) throw await failure(r);
  return r.json();
}

/**
 * GET /v1/events as an EventSource (which resumes with Last-Event-ID by itself after a drop).
 * `onEvent(data, id)` gets each event's JSON; `onState('open'|'error')` the connection's.
 */
export function events(onEvent, onState) {
  const names = [
    'job_started', 'job_assigned', 'job_progress', 'job_finished', 'job_failed', 'job_cancelled',
    'level_published', 'level_changed', 'level_removed',
    'grade_published', 'grade_changed', 'grade_removed', 'lagged',
  ];
  const source = new EventSource('/v1/events');
  for (const name of names) {
    source.addEventListener(name, (e) => {
      try {
        onEvent(JSON.parse(e.data), e.lastEventId ? Number(e.lastEventId) : null);
      } catch (err) {
        console.error('bad event', name, err);
      }
    });
  }
  source.onopen = () => onState('open');
  source.onerror = () => onState(source.readyState === EventSource.CLOSED ? 'closed' : 'error');
  return source;
}
