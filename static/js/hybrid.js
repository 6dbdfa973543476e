/* The hybrid axis (docs/hybrid.md): the slide and the Y axis position together over time (and their sum,
 * the tool's radial position), the produced surface against the plan along x with the tolerance band and
 * the blocks to repeat (GET /api/nc/surface, /api/nc/blocks), the coordination mode selector
 * (PATCH /api/coordination) and the repeat of the out-of-tolerance blocks (POST /api/nc/repeat).
 * Positions in µm, + towards the material. */

import { api } from './api.js';
import { $, cssVar as C } from './dom.js';
import { MAX_POINTS, axis, slice, unitVal, xAxis, xRange, xSeries } from './charts.js';
import { showResult } from './controls.js';
import { lowerBound } from './history.js';
import { mf, onState, unitOf } from './state.js';

const REDRAW_MS = 200;             // the axis chart's redraw period
const NC_POLL_MS = 1000;           // surface and block records, while the machine time moves on
const BLOCK_SHADE = 'rgba(255, 123, 114, 0.16)';
const TOL_BAND = 'rgba(86, 211, 100, 0.12)';

// visible: the panel is on screen (off screen it neither redraws nor polls: the page's other charts keep
// the main thread)
const hy = mf.hybrid = { axisChart: null, surfaceChart: null, blocks: null, surface: null, polledAt: null, visible: false };

const blockListeners = [];
/** fn(records) after each poll of the block records (GET /api/nc/blocks), fn(null) when a new run drops
 * them: the program's table (program.js) reads what this panel polls. */
export function onBlocks(fn) { blockListeners.push(fn); }
function publishBlocks() { for (const fn of blockListeners) fn(hy.blocks); }

function makeAxisChart() {
  const sU = unitOf('t_s') || 's', yU = unitOf('axis_um') || 'µm';
  return new uPlot({
    width: 600, height: 170,
    scales: { x: { time: false } },
    cursor: { drag: { x: false, y: false } },
    series: [
      xSeries(sU),
      { label: 'slide', stroke: C('--act'), width: 1.5, value: unitVal(yU, 1) },
      { label: 'Y axis', stroke: C('--ref'), width: 1.8, value: unitVal(yU, 1) },
      { label: 'tool (axis + slide)', stroke: C('--cmd'), width: 1.2, dash: [6, 3], value: unitVal(yU, 1) },
    ],
    axes: [xAxis(sU), axis({ values: (u, vals) => vals.map((v) => v.toFixed(0) + ' ' + yU) })],
  }, [[], [], [], []], $('ch-axis'));
}

// the x ranges of the blocks out of tolerance, shaded over the whole height of the surface plot
function drawBlocks(u) {
  const bad = (hy.blocks && hy.blocks.blocks || []).filter((b) => b.cut && !b.within_tolerance);
  const { left, top, width, height } = u.bbox;
  const ctx = u.ctx;
  ctx.save();
  ctx.fillStyle = BLOCK_SHADE;
  ctx.font = `${11 * devicePixelRatio}px system-ui, sans-serif`;
  for (const b of bad) {
    const x0 = Math.max(left, u.valToPos(b.x_from_mm, 'x', true));
    const x1 = Math.min(left + width, u.valToPos(b.x_to_mm, 'x', true));
    if (x1 <= x0) continue;
    ctx.fillRect(x0, top, x1 - x0, height);
    ctx.fillStyle = C('--bad');
    ctx.fillText('N' + b.number, x0 + 3 * devicePixelRatio, top + 12 * devicePixelRatio);
    ctx.fillStyle = BLOCK_SHADE;
  }
  ctx.restore();
}

function makeSurfaceChart() {
  const mm = 'mm', yU = unitOf('deviation_um') || 'µm';
  return new uPlot({
    width: 600, height: 170,
    scales: { x: { time: false } },
    cursor: { drag: { x: false, y: false } },
    series: [
      { label: 'x', value: (u, v) => (v == null ? '—' : v.toFixed(2) + ' ' + mm) },
      { label: 'produced', stroke: C('--force'), width: 1.5, value: unitVal(yU, 1) },
      { label: 'planned', stroke: C('--ref'), width: 1.5, dash: [7, 4], value: unitVal(yU, 1) },
      { label: '+tolerance', stroke: 'rgba(86, 211, 100, 0.75)', width: 1, value: unitVal(yU, 1) },
      { label: '−tolerance', stroke: 'rgba(86, 211, 100, 0.75)', width: 1, value: unitVal(yU, 1) },
    ],
    bands: [{ series: [3, 4], fill: TOL_BAND }],
    axes: [xAxis(mm), axis({ values: (u, vals) => vals.map((v) => v.toFixed(0) + ' ' + yU) })],
    hooks: { drawClear: [drawBlocks] },
  }, [[], [], [], [], []], $('ch-surface'));
}

function sizeHybrid() {
  for (const u of [hy.axisChart, hy.surfaceChart]) {
    const w = Math.max(200, Math.floor(u.root.parentElement.clientWidth));
    if (u.width !== w) u.setSize({ width: w, height: u.height });
  }
}

function drawAxis() {
  if (mf.frozen || !hy.axisChart || !hy.visible) return;
  const b = mf.buffers;
  const xr = xRange();
  if (!xr) {   // a new run before its first sample
    if (hy.axisChart.data[0].length) hy.axisChart.setData(hy.axisChart.series.map(() => []));
    return;
  }
  const i0 = lowerBound(b.t, xr.min);
  const stride = Math.max(1, Math.ceil((b.t.length - i0) / MAX_POINTS));
  hy.axisChart.setData(slice([b.t, b.slide, b.axis, b.radial], i0, stride), false);
  hy.axisChart.setScale('x', xr);
}

function drawSurface() {
  const s = hy.surface;
  if (!s || !hy.surfaceChart) return;
  const tol = s.tolerance_um;
  const hi = s.planned_um.map((p) => p + tol), lo = s.planned_um.map((p) => p - tol);
  hy.surfaceChart.setData([s.x_mm, s.surface_um, s.planned_um, hi, lo]);
}

/** The blocks a repeat pass can bring within tolerance: cut, out of tolerance, and not by an overcut (the
 * records' reason: an overcut cannot be repaired, stock left over the tolerance can). */
export function repairable(r) {
  return r.blocks.filter((b) => b.cut && !b.within_tolerance && !(b.max_overcut_um > r.tolerance_um));
}

/** Whether the repeat can repair anything now, and why (not) in the records' own words. */
function repeatWhy(r) {
  if (!r) return [false, 'no block records yet'];
  if (r.repeating) return [false, 'a repeat pass is running'];
  const fix = repairable(r);
  const lost = r.blocks.filter((b) => b.cut && !b.within_tolerance && b.max_overcut_um > r.tolerance_um);
  const lostTxt = lost.map((b) => `N${b.number} ${b.reason}`).join('; ');
  if (fix.length) {
    return [true, `repeats ${fix.map((b) => 'N' + b.number).join(', ')} (stock left over the tolerance)` +
      (lost.length ? `; not ${lostTxt}` : '')];
  }
  if (lost.length) return [false, `nothing a repeat can repair: ${lostTxt}`];
  if (!r.blocks.some((b) => b.cut)) return [false, 'no block cut yet: nothing to repeat'];
  return [false, `every block cut is within ±${r.tolerance_um} µm: nothing to repeat`];
}

function renderBlocks() {
  const r = hy.blocks;
  const btn = $('btn-repeat');
  const [can, why] = repeatWhy(r);
  btn.disabled = !can;
  btn.title = why;
  if ($('repeat-why').textContent !== why) $('repeat-why').textContent = why;
  if (!r) { $('nc-status').textContent = '—'; return; }
  const bad = r.out_of_tolerance;
  $('nc-status').textContent = r.repeating
    ? `repeat pass running: blocks ${r.repeat_blocks.join(', ') || '(returning)'}`
    : bad.length ? `out of tolerance (±${r.tolerance_um} µm): ${r.blocks.filter((b) => bad.includes(b.number))
      .map((b) => `N${b.number} ${b.max_overcut_um > r.tolerance_um ? 'overcut' : 'stock'}`).join(', ')}`
      : `${r.blocks.filter((b) => b.cut).length} of ${r.blocks.length} blocks cut, all within ±${r.tolerance_um} µm`;
}

/** Fetch the block records and the surface now (and redraw them). */
export async function pollNc() {
  const run = hy.runId;
  try {
    const [blocks, surface] = await Promise.all([api('GET', '/api/nc/blocks'), api('GET', '/api/nc/surface?max_points=2000')]);
    if (run !== hy.runId) return;   // asked before a new run began: the next poll asks again
    hy.blocks = blocks;
    hy.surface = surface;
    renderBlocks();
    drawSurface();
    publishBlocks();
  } catch (e) { /* the next poll tries again; the link's own status says when the server is away */ }
}

function syncCoordination(st) {
  const c = st && st.coordination;
  if (!c) return;
  if (st.run_id !== hy.runId) {   // a new run (reset, scenario load): the last run's surface and blocks go
    hy.runId = st.run_id;
    hy.lastPoll = 0;
    hy.polledAt = null;
    hy.blocks = null;
    hy.surface = null;
    renderBlocks();
    publishBlocks();
    if (hy.surfaceChart && hy.surfaceChart.data[0].length) hy.surfaceChart.setData(hy.surfaceChart.series.map(() => []));
  }
  const sel = $('in-coordination');
  if (document.activeElement !== sel && !sel.dataset.dirty) sel.value = c.mode;
  const rc = $('in-recentre');
  if (document.activeElement !== rc && !rc.dataset.dirty) rc.value = c.recentre_rad_s;
  $('coordination-now').textContent = `now ${c.mode}, re-centring ${c.recentre_rad_s} rad/s, allowance ${c.allowance_um} µm` +
    (Number.isFinite(st.axis_um) ? ` · Y ${st.axis_um.toFixed(1)} µm` : '') +
    (st.allowance_limited ? ' · the allowance limits the force' : '');
  // a new machine time: the block records may have changed (throttled to NC_POLL_MS of wall time)
  if (hy.visible && st.t_s !== hy.polledAt && !(hy.lastPoll > performance.now() - NC_POLL_MS)) {
    hy.polledAt = st.t_s;
    hy.lastPoll = performance.now();
    pollNc();
  }
}

function wireHybrid() {
  const form = $('f-coordination');
  for (const el of [$('in-coordination'), $('in-recentre')]) el.addEventListener('input', () => { el.dataset.dirty = '1'; });
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    const out = $('err-coordination');
    const body = { mode: $('in-coordination').value };
    const raw = $('in-recentre').value.trim();
    if (raw !== '') body.recentre_rad_s = Number(raw);
    try {
      const st = await api('PATCH', '/api/coordination', body);
      delete $('in-coordination').dataset.dirty;
      delete $('in-recentre').dataset.dirty;
      showResult(out, null, `coordination ${st.coordination.mode}, re-centring ${st.coordination.recentre_rad_s} rad/s`);
    } catch (e) { showResult(out, e); }
  });
  $('btn-repeat').addEventListener('click', async () => {
    const out = $('err-repeat');
    const blocks = hy.blocks ? repairable(hy.blocks).map((b) => b.number) : [];
    if (!blocks.length) return;
    try {
      const st = await api('POST', '/api/nc/repeat', { blocks });
      showResult(out, null, `repeating blocks ${st.repeat_blocks.join(', ')}`);
      hy.lastPoll = 0;
      pollNc();
    } catch (e) { showResult(out, e); }
  });
}

/** The hybrid-axis panel: its two charts, its controls, its redraw and its polling. */
export function makeHybrid() {
  hy.axisChart = makeAxisChart();
  hy.surfaceChart = makeSurfaceChart();
  sizeHybrid();
  new ResizeObserver(sizeHybrid).observe($('hybrid-panel'));
  new IntersectionObserver((entries) => {
    hy.visible = entries.some((e) => e.isIntersecting);
    if (hy.visible) { drawAxis(); hy.lastPoll = 0; hy.polledAt = null; if (mf.state) syncCoordination(mf.state); }
  }).observe($('hybrid-panel'));
  wireHybrid();
  onState(syncCoordination);
  setInterval(drawAxis, REDRAW_MS);
  if (location.hash === '#hybrid-panel') requestAnimationFrame(() => $('hybrid-panel').scrollIntoView());
}
