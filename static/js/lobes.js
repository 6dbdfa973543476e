/* The stability lobes of the scenario's tool point (GET /api/structure, then GET /api/lobes; docs/api.md,
 * docs/physics.md): the limiting depth of cut a_lim (mm) over the spindle speed (1/min) by
 * semi-discretisation (the unstable region above it shaded) and by the zero-order solution, for the
 * scenario's cutter and nominal width of cut; the operating point now (the state's spindle speed and
 * a_p) marked as it moves, red above the boundary. A scenario without [machine.structure] has no lobes:
 * the panel says why (the server's words) and asks for nothing more. The lobes are computed again only
 * when the structure or the cut they depend on changes, or the speed leaves their range. */

import { api } from './api.js';
import { $, cssVar as C } from './dom.js';
import { axis } from './charts.js';
import { sig } from './format.js';
import { mf, onState } from './state.js';

// speeds of a computation: 61 (333 rpm apart over 5000 … 25000), or `?lobes=N` in the page's address
// (the server's 2 … 101: fewer for a weak machine, the semi-discretisation costs per speed)
const POINTS = (() => {
  const n = Number(new URLSearchParams(location.search).get('lobes'));
  return Number.isInteger(n) && n >= 2 && n <= 101 ? n : 61;
})();
const RPM_RANGE = [5000, 25000]; // widened to hold the operating speed with a margin
const MARK_MS = 250;             // the operating point's redraw period at most
const UNSTABLE = 'rgba(255, 123, 114, 0.12)';

const lb = mf.lobes = { chart: null, structure: null, body: null, key: null, busy: false, visible: false,
  point: null, drawnPoint: null, error: null };

/** a_lim (mm) of the SD boundary at rpm, linear between the computed speeds; null outside them or
 * where a neighbour is stable up to ap_max_mm; Infinity where both are. */
export function limitAt(b, rpm) {
  const r = b.rpm;
  if (!(rpm >= r[0] && rpm <= r[r.length - 1])) return null;
  let i = 0;
  while (i < r.length - 2 && r[i + 1] < rpm) i++;
  const a0 = b.sd_mm[i], a1 = b.sd_mm[i + 1];
  if (a0 == null && a1 == null) return Infinity;
  if (a0 == null || a1 == null) return null;
  const f = (rpm - r[i]) / (r[i + 1] - r[i]);
  return a0 + f * (a1 - a0);
}

function drawPoint(u) {
  const b = lb.body, p = lb.point;
  if (!b || !p) return;
  const ctx = u.ctx;
  const { left, top, width, height } = u.bbox;
  const x = u.valToPos(p.rpm, 'x', true), y = u.valToPos(Math.min(p.ap, u.scales.y.max), 'y', true);
  if (x < left || x > left + width) return;
  const lim = limitAt(b, p.rpm);
  const above = lim != null && p.ap >= lim;
  const d = devicePixelRatio;
  ctx.save();
  ctx.strokeStyle = above ? C('--bad') : C('--ok');
  ctx.fillStyle = ctx.strokeStyle;
  ctx.lineWidth = 1 * d;
  ctx.setLineDash([2 * d, 3 * d]);
  ctx.beginPath();
  ctx.moveTo(x, top + height);
  ctx.lineTo(x, y);
  ctx.stroke();
  ctx.setLineDash([]);
  ctx.beginPath();
  ctx.arc(x, y, 5 * d, 0, 2 * Math.PI);
  ctx.fill();
  ctx.font = `${11 * d}px system-ui, sans-serif`;
  ctx.textBaseline = 'alphabetic';  // uPlot leaves its axes' baseline set
  ctx.textAlign = x > left + width - 90 * d ? 'right' : 'left';
  ctx.fillText('now', x + (ctx.textAlign === 'right' ? -8 : 8) * d, y - 6 * d);
  ctx.restore();
  lb.drawnPoint = { ...p };
}

// flip (period-doubling) boundaries: a small cross on the SD curve
function drawFlips(u) {
  const b = lb.body;
  if (!b) return;
  const ctx = u.ctx, d = devicePixelRatio;
  ctx.save();
  ctx.strokeStyle = C('--e1');
  ctx.lineWidth = 1.2 * d;
  b.sd_kind.forEach((k, i) => {
    if (k !== 'flip' || b.sd_mm[i] == null || b.sd_mm[i] > u.scales.y.max) return;
    const x = u.valToPos(b.rpm[i], 'x', true), y = u.valToPos(b.sd_mm[i], 'y', true);
    ctx.beginPath();
    ctx.moveTo(x - 3 * d, y - 3 * d); ctx.lineTo(x + 3 * d, y + 3 * d);
    ctx.moveTo(x - 3 * d, y + 3 * d); ctx.lineTo(x + 3 * d, y - 3 * d);
    ctx.stroke();
  });
  ctx.restore();
}

function makeChart() {
  const mm = (u, v) => (v == null ? '—' : sig(v, 3) + ' mm');
  return new uPlot({
    width: 600, height: 200,
    scales: { x: { time: false }, y: { range: (u) => [0, lb.yMax || 5] } },
    cursor: { drag: { x: false, y: false } },
    series: [
      { label: 'n', value: (u, v) => (v == null ? '—' : sig(v, 5) + ' 1/min') },
      { label: 'a_lim SD', stroke: C('--force'), width: 1.6, value: mm, fill: UNSTABLE, fillTo: (u) => u.scales.y.max },
      { label: 'a_lim zero-order', stroke: C('--muted'), width: 1.2, dash: [6, 4], value: mm },
    ],
    axes: [
      axis({ size: 30, space: 60, values: (u, vals) => vals.map((v) => sig(v, 4)), label: 'spindle speed (1/min)',
        labelSize: 16, labelFont: '11px system-ui, sans-serif' }),
      axis({ values: (u, vals) => vals.map((v) => sig(v, 3) + ' mm') }),
    ],
    hooks: { draw: [drawFlips, drawPoint] },
  }, [[], [], []], $('ch-lobes'));
}

function size() {
  const u = lb.chart;
  const w = Math.max(200, Math.floor(u.root.parentElement.clientWidth));
  if (u.width !== w) u.setSize({ width: w, height: u.height });
}

function yMax(b, ap) {
  const finite = b.sd_mm.filter((v) => v != null);
  const low = finite.length ? Math.min(...finite) : b.ap_max_mm;
  return Math.min(b.ap_max_mm, Math.max(2.5 * low, 1.5 * (ap || 0), 0.5));
}

function setNote(html) { $('lobes-note').innerHTML = html; }

function renderNote() {
  const s = lb.structure, b = lb.body, p = lb.point;
  if (lb.error) { setNote(`no lobes: ${lb.error}`); return; }
  if (!s) { setNote('—'); return; }
  if (!s.has_structure) { setNote(`No lobes for ${s.scenario}: ${s.reason}.`); return; }
  if (!b) { setNote(`computing the lobes (semi-discretisation at ${POINTS} speeds: seconds, longer on a busy machine)…`); return; }
  const modes = s.modes.map((m) => `${m.direction} ${sig(m.frequency_hz, 4)} Hz ζ ${sig(m.damping, 3)}`).join(', ');
  let now = '';
  if (p) {
    const lim = limitAt(b, p.rpm);
    const head = `now ${sig(p.rpm, 5)} 1/min, a<sub>p</sub> ${p.ap.toFixed(2)} mm`;
    if (lim === null) now = `${head}: outside the computed speeds or between an open and a closed lobe`;
    else if (lim === Infinity) now = `${head}: <span class="ok">stable</span> up to ${b.ap_max_mm} mm here`;
    else {
      now = `${head} against a<sub>lim</sub> ≈ ${lim.toFixed(2)} mm (between computed speeds): ` +
        (p.ap >= lim ? '<span class="bad">above the boundary: chatter expected</span>' : '<span class="ok">below: stable</span>');
    }
    if (Number.isFinite(p.ae) && Math.abs(p.ae - s.ae_mm) > 0.05 * s.ae_mm) {
      now += ` · the cut is at a<sub>e</sub> ${p.ae.toFixed(3)} mm now, the lobes are for ${sig(s.ae_mm, 3)} mm`;
    }
  }
  setNote(`${s.teeth} teeth, ${s.up_milling ? 'up' : 'down'} milling, a<sub>e</sub> ${sig(s.ae_mm, 3)} mm ` +
    `(a/D ${sig(b.radial_immersion, 3)}) · modes ${modes} · ✕ flip boundary` + (now ? ' · ' + now : ''));
}

function show(b) {
  lb.body = b;
  lb.yMax = yMax(b, lb.point && lb.point.ap);
  lb.chart.setData([b.rpm, b.sd_mm, b.zoa_mm]);
  lb.chart.setScale('x', { min: b.rpm[0], max: b.rpm[b.rpm.length - 1] });
  renderNote();
}

// the default speeds, widened to hold the operating speed 10 % inside either end
function range(rpm) {
  const lo = Math.max(100, Math.min(RPM_RANGE[0], rpm / 1.1)), hi = Math.min(100000, Math.max(RPM_RANGE[1], 1.1 * rpm));
  return [Math.round(lo), Math.round(hi)];
}

/** The structure now, and the lobes when they are new to the page (or the speed left their range). */
export async function loadLobes() {
  if (!mf.state) return;
  if (lb.busy) { lb.again = true; return; }   // asked again while a request is out: once more after it
  lb.busy = true;
  lb.again = false;
  try {
    const s = await api('GET', '/api/structure');
    lb.structure = s;
    lb.error = null;
    if (!s.has_structure) {
      lb.body = null; lb.key = null;
      lb.chart.setData([[], [], []]);
      renderNote();
      return;
    }
    const rpm = mf.state.spindle_rpm;
    const held = lb.body && rpm >= lb.body.rpm[0] && rpm <= lb.body.rpm[lb.body.rpm.length - 1];
    const [lo, hi] = held ? [lb.body.rpm[0], lb.body.rpm[lb.body.rpm.length - 1]] : range(rpm);
    const key = JSON.stringify([s.modes, s.teeth, s.up_milling, s.diameter_mm, s.ae_mm, lo, hi]);
    if (key === lb.key) { renderNote(); return; }
    lb.body = null;
    renderNote();
    const b = await api('GET', `/api/lobes?rpm_min=${lo}&rpm_max=${hi}&points=${POINTS}`);
    lb.key = key;
    show(b);
  } catch (e) {
    lb.error = e.message;
    renderNote();
  } finally {
    lb.busy = false;
    if (lb.again) loadLobes();
  }
}

function follow(st) {
  lb.point = { rpm: st.spindle_rpm, ap: st.ap_mm, ae: st.ae_mm };
  // a new scenario (or a reset, which may come with one): look at its structure again
  const run = `${st.run_id}`;
  if (run !== lb.run && lb.visible) { lb.run = run; loadLobes(); }
  else if (lb.body && lb.visible && !(st.spindle_rpm >= lb.body.rpm[0] && st.spindle_rpm <= lb.body.rpm[lb.body.rpm.length - 1])) loadLobes();
}

function redrawPoint() {
  const p = lb.point, q = lb.drawnPoint;
  if (!lb.visible || !lb.body || !p || (q && q.rpm === p.rpm && q.ap === p.ap && q.ae === p.ae)) return;
  const y = yMax(lb.body, p.ap);
  if (y !== lb.yMax) { lb.yMax = y; lb.chart.setScale('y', { min: 0, max: y }); } else lb.chart.redraw(false, false);
  renderNote();
}

/** The lobes chart: loaded when the panel first comes on screen and for every new run after, the
 * operating point redrawn as the state moves it. */
export function makeLobes() {
  lb.chart = makeChart();
  size();
  new ResizeObserver(size).observe($('physics-panel'));
  new IntersectionObserver((entries) => {
    lb.visible = entries.some((e) => e.isIntersecting);
    if (lb.visible && mf.state) follow(mf.state);
  }).observe($('ch-lobes'));
  onState(follow);
  setInterval(redrawPoint, MARK_MS);
}
