/* The force spectrum of the live cut (GET /api/spectrum, docs/api.md): amplitude (N, log scale) over
 * frequency (Hz) of the dynamometer's feed and feed-normal force F_f, F_fn and of the controlled
 * revolution mean F, over the newest whole revolutions at the present spindle speed. Marked: the
 * tooth-passing harmonics, the other spindle harmonics (the first, 1×/rev, is runout's), where the tooth
 * harmonics above the Nyquist frequency fold to, and the dynamometer's noise floor. The note under the
 * chart reads the once-per-revolution and the first tooth harmonic off every channel: runout's 1×/rev is
 * in F_f and F_fn, not in F. Asked once a second while the panel is on screen and the charts are live. */

import { api } from './api.js';
import { $, cssVar as C } from './dom.js';
import { axis } from './charts.js';
import { sig } from './format.js';
import { mf } from './state.js';

const POLL_MS = 1000;
const FLOOR_N = 1e-4;           // the log axis starts here: a smaller amplitude is drawn on it
const TOOTH = 'rgba(86, 211, 100, 0.55)';
const SPINDLE = 'rgba(255, 166, 87, 0.45)';
const ALIAS = 'rgba(164, 177, 189, 0.45)';
const SERIES = [
  { key: 'ff_n', label: 'F_f measured', colour: '--force' },
  { key: 'ffn_n', label: 'F_fn measured', colour: '--cmd' },
  { key: 'force_n', label: 'F mean (controlled)', colour: '--ref' },
];

const sp = mf.spectrum = { chart: null, body: null, visible: false, busy: false, askedAt: null, error: null };

const amp = (u, v) => (v == null ? '—' : (v <= FLOOR_N ? '< ' + sig(FLOOR_N, 2) : sig(v, 3)) + ' N');

// a vertical mark at f (Hz) across the plot, and its label at the top or the bottom where there is room
function vline(u, f, colour, dash, label, bottom) {
  const { left, top, width, height } = u.bbox;
  const x = u.valToPos(f, 'x', true);
  if (x < left || x > left + width) return;
  const ctx = u.ctx;
  ctx.strokeStyle = colour;
  ctx.setLineDash(dash.map((d) => d * devicePixelRatio));
  ctx.beginPath();
  ctx.moveTo(x, top);
  ctx.lineTo(x, top + height);
  ctx.stroke();
  if (label) {
    ctx.setLineDash([]);
    ctx.fillStyle = colour.replace(/[\d.]+\)$/, '1)');
    ctx.fillText(label, x + 2 * devicePixelRatio, bottom ? top + height - 3 * devicePixelRatio : top + 10 * devicePixelRatio);
  }
}

function drawMarks(u) {
  const b = sp.body;
  if (!b || !b.ready) return;
  const ctx = u.ctx;
  ctx.save();
  ctx.lineWidth = 1 * devicePixelRatio;
  ctx.font = `${10 * devicePixelRatio}px system-ui, sans-serif`;
  ctx.textAlign = 'left';           // uPlot leaves its axes' alignment set
  ctx.textBaseline = 'alphabetic';
  const px = (f) => u.valToPos(f, 'x', true);
  const every = Math.max(1, Math.ceil(26 * devicePixelRatio / Math.max(1, px(b.tooth_hz) - px(0))));
  for (const a of b.aliases) vline(u, a.freq_hz, ALIAS, [1, 3], '');
  b.harmonics_hz.forEach((f, i) => {
    const k = i + 1;
    if (k % b.teeth === 0) {
      const j = k / b.teeth;
      vline(u, f, TOOTH, [], (j - 1) % every === 0 ? j + 'T' : '');
    } else {
      vline(u, f, SPINDLE, [3, 3], k === 1 ? '1×/rev' : '', true);
    }
  });
  const { left, top, width, height } = u.bbox;
  const y = u.valToPos(b.noise_floor_n, 'y', true);
  if (b.noise_floor_n > 0 && y >= top && y <= top + height) {
    ctx.strokeStyle = 'rgba(230, 237, 243, 0.45)';
    ctx.setLineDash([6 * devicePixelRatio, 4 * devicePixelRatio]);
    ctx.beginPath();
    ctx.moveTo(left, y);
    ctx.lineTo(left + width, y);
    ctx.stroke();
    ctx.setLineDash([]);
    // the label on a patch of the panel's colour: the noise it names runs through it
    const label = 'noise floor', d = devicePixelRatio;
    const w = ctx.measureText(label).width, x = left + width - w - 8 * d;
    ctx.fillStyle = C('--panel');
    ctx.fillRect(x - 2 * d, y - 13 * d, w + 4 * d, 11 * d);
    ctx.fillStyle = 'rgba(230, 237, 243, 0.85)';
    ctx.fillText(label, x, y - 4 * d);
  }
  ctx.restore();
}

function makeChart() {
  return new uPlot({
    width: 600, height: 200,
    scales: { x: { time: false }, y: { distr: 3, range: (u, lo, hi) => uPlot.rangeLog(FLOOR_N, Math.max(10 * FLOOR_N, hi || 1), 10, true) } },
    cursor: { drag: { x: true, y: false } },
    series: [
      { label: 'f', value: (u, v) => (v == null ? '—' : sig(v, 4) + ' Hz') },
      ...SERIES.map((s) => ({ label: s.label, stroke: C(s.colour), width: 1.2, value: amp })),
    ],
    axes: [
      axis({ size: 30, space: 50, values: (u, vals) => vals.map((v) => sig(v, 4)), label: 'frequency (Hz)',
        labelSize: 16, labelFont: '11px system-ui, sans-serif' }),
      axis({ values: (u, vals) => vals.map((v) => (Math.abs(Math.log10(v) - Math.round(Math.log10(v))) < 1e-9 ? sig(v, 1) + ' N' : '')) }),
    ],
    hooks: { draw: [drawMarks] },
  }, [[], [], [], []], $('ch-spectrum'));
}

function size() {
  const u = sp.chart;
  const w = Math.max(200, Math.floor(u.root.parentElement.clientWidth));
  if (u.width !== w) u.setSize({ width: w, height: u.height });
}

// the once-per-revolution and the first tooth harmonic of every channel, and what the window is
function note(b) {
  if (!b.ready) return b.reason || '—';
  const at = (k) => SERIES.filter((s) => b.channels[s.key])
    .map((s) => `${s.label.split(' ')[0]} ${sig(b.channels[s.key].harmonics_n[k - 1], 3)} N`).join(', ');
  const parts = [`${sig(b.spindle_rpm, 5)} 1/min · ${b.revolutions} rev over ${(b.samples * b.ts_s).toFixed(2)} s · Δf ${sig(b.resolution_hz, 3)} Hz`,
    `1×/rev ${sig(b.spindle_hz, 4)} Hz: ${at(1)}`];
  if (b.teeth > 1 && b.harmonics_hz.length >= b.teeth) parts.push(`tooth ${sig(b.tooth_hz, 4)} Hz: ${at(b.teeth)}`);
  if (b.aliases.length) parts.push(`${b.aliases.length} tooth harmonics above ${sig(b.nyquist_hz, 4)} Hz fold in between (grey)`);
  return parts.join(' · ');
}

function show(b) {
  sp.body = b;
  $('spectrum-note').textContent = note(b);
  if (!b.ready) { sp.chart.setData([[], [], [], []]); return; }
  const floor = (a) => (a ? a.amplitude_n.slice(1).map((v) => Math.max(v, FLOOR_N)) : b.freq_hz.slice(1).map(() => null));
  sp.chart.setData([b.freq_hz.slice(1), ...SERIES.map((s) => floor(b.channels[s.key]))], true);
  sp.chart.setScale('x', { min: 0, max: b.nyquist_hz });
}

/** Ask for the spectrum now (unless asked at this machine time already, or a request is still out). */
export async function pollSpectrum() {
  const st = mf.state;
  if (sp.busy || !st) return;
  const seconds = $('in-spectrum-s').value;
  const key = `${st.run_id}:${st.t_s}:${seconds}`;
  if (key === sp.askedAt) return;   // paused: nothing new to transform
  sp.busy = true;
  try {
    const points = Math.max(16, Math.min(25001, sp.chart.width));   // a point a pixel: each the peak of its bins
    const b = await api('GET', `/api/spectrum?seconds=${seconds}&max_points=${points}`);
    sp.askedAt = key;
    sp.error = null;
    show(b);
  } catch (e) {
    sp.error = e.message;
    $('spectrum-note').textContent = 'no spectrum: ' + e.message;
  } finally {
    sp.busy = false;
  }
}

/** The spectrum chart, its polling while on screen and live, its window selector. */
export function makeSpectrum() {
  sp.chart = makeChart();
  size();
  new ResizeObserver(size).observe($('physics-panel'));
  new IntersectionObserver((entries) => {
    sp.visible = entries.some((e) => e.isIntersecting);
    if (sp.visible && !mf.frozen) pollSpectrum();
  }).observe($('ch-spectrum'));
  $('in-spectrum-s').addEventListener('change', () => pollSpectrum());
  setInterval(() => { if (sp.visible && !mf.frozen) pollSpectrum(); }, POLL_MS);
}
