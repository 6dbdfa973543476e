/* What the page knows: one store, exposed as `window.millforce` so that tests and curious engineers can
 * look inside; the server's telemetry channels and sample time; and the renderers that follow each new
 * state snapshot. Nothing here is a copy of a server constant: the sample time is the state's `ts_s`
 * (or, before the first state, the one `GET /api/channels` reports). */

export const mf = window.millforce = {
  state: null,
  channels: null,      // [{name, unit, dtype, no_value, label}] from GET /api/channels
  tsS: null,           // controller sample time, s, from the server
  charts: {},
  scenarios: [],
  controllers: [],     // GET /api/controllers: the built-ins and the plugins, with their tunables
  events: [],
  resets: [],          // {t, est}
  scene: null,         // {url} or {error}
  conn: 'connecting',
  frames: 0,
  polls: 0,
  frozen: false,
  windowS: 10,
  validateClient: true,   // tests switch this off to exercise the server's own refusal
  buffers: null,
  lastEventId: 0,
  newestEventId: undefined,
  estFromSamples: false,
};

/** The controller's sample time in s: the state's own when it has one, else the channel list's. */
export function sampleTime(st = mf.state) {
  const ts = st && Number.isFinite(st.ts_s) && st.ts_s > 0 ? st.ts_s : mf.tsS;
  if (!(Number.isFinite(ts) && ts > 0)) throw new Error('the server reports no sample time (ts_s)');
  return ts;
}

/** The telemetry channel `name` as the server describes it, or undefined. */
export function channel(name) {
  return (mf.channels || []).find((c) => c.name === name);
}

/** The unit of a telemetry channel ('' when the server names none). */
export const unitOf = (name) => (channel(name) || {}).unit || '';

/** The slide's travel limit in µm of a state (null when the state has none). */
export function travelUm(st) {
  if (!st) return null;
  const t = (st.tuning && st.tuning.travel_um) || st.travel_um;
  return Number.isFinite(t) && t > 0 ? t : null;
}

const renderers = [];
/** fn(state) runs for every new state snapshot, in the order of registration. */
export function onState(fn) { renderers.push(fn); }

/** A new snapshot: keep it and hand it to every renderer. */
export function publishState(st) {
  mf.state = st;
  for (const fn of renderers) fn(st);
}
