/* The loop analysis beside the pole-zero map: a Bode plot of the open loop L = B·S/(A·R) of the design
 * in use (GET /api/analysis, which the server recomputes at most twice a second, only when the design
 * changed), with the gain and phase margins and the peak of the sensitivity function. */

import { api } from './api.js';
import { $, cssVar as C } from './dom.js';
import { fmt, sig } from './format.js';

const POLL_MS = 1000;
const W = 300;
const H = 80; // each of the two panes (magnitude, phase)

function path(xs, ys, x0, x1, y0, y1, top) {
  const px = (x) => ((Math.log10(x) - x0) / (x1 - x0)) * W;
  const py = (y) => top + (1 - (Math.min(y1, Math.max(y0, y)) - y0) / (y1 - y0)) * H;
  let d = '';
  xs.forEach((x, i) => { if (Number.isFinite(ys[i])) d += (d ? 'L' : 'M') + px(x).toFixed(1) + ' ' + py(ys[i]).toFixed(1); });
  return { d, px, py };
}

function draw(an) {
  const svg = $('bode');
  if (!an || !an.available) {
    svg.innerHTML = `<text x="${W / 2}" y="${H}" fill="#a4b1bd" font-size="11" text-anchor="middle">no model in mode ${an ? an.mode : '—'}</text>`;
    $('bode-margins').textContent = '—';
    svg.setAttribute('aria-label', 'Bode plot: no model');
    return;
  }
  const w = an.w_rad_s;
  const x0 = Math.log10(w[0]);
  const x1 = Math.log10(w[w.length - 1]);
  const mag = an.open_loop_mag_db;
  const ph = an.open_loop_phase_deg;
  const m0 = Math.max(-60, Math.floor(Math.min(...mag.filter(Number.isFinite)) / 20) * 20);
  const m1 = Math.min(80, Math.ceil(Math.max(...mag.filter(Number.isFinite)) / 20) * 20);
  const p0 = Math.floor(Math.min(...ph) / 90) * 90;
  const p1 = Math.ceil(Math.max(...ph) / 90) * 90;
  const top2 = H + 14;
  const a = path(w, mag, x0, x1, m0, m1 === m0 ? m0 + 20 : m1, 0);
  const b = path(w, ph, x0, x1, p0, p1 === p0 ? p0 + 90 : p1, top2);
  const parts = [];
  for (let e = Math.ceil(x0); e <= x1; e++) {
    const x = a.px(10 ** e);
    parts.push(`<line x1="${x}" y1="0" x2="${x}" y2="${top2 + H}" stroke="#2b3642"/>`,
      `<text x="${x + 2}" y="${top2 + H - 2}" font-size="9" fill="#8b98a5">10${e === 0 ? '⁰' : '^' + e}</text>`);
  }
  parts.push(`<line x1="0" y1="${a.py(0)}" x2="${W}" y2="${a.py(0)}" stroke="#8b98a5" stroke-dasharray="3 3"/>`);
  if (p0 <= -180 && -180 <= p1) parts.push(`<line x1="0" y1="${b.py(-180)}" x2="${W}" y2="${b.py(-180)}" stroke="#8b98a5" stroke-dasharray="3 3"/>`);
  parts.push(`<path d="${a.d}" fill="none" stroke="${C('--force') || '#4cc2ff'}" stroke-width="1.5"/>`);
  parts.push(`<path d="${b.d}" fill="none" stroke="${C('--e1') || '#ffb74d'}" stroke-width="1.5"/>`);
  if (Number.isFinite(an.phase_margin_w_rad_s)) {
    const x = a.px(an.phase_margin_w_rad_s);
    parts.push(`<circle cx="${x}" cy="${a.py(0)}" r="3" fill="${C('--ok') || '#3fb950'}"/>`);
  }
  if (Number.isFinite(an.gain_margin_w_rad_s)) {  // on the phase curve, where it crosses −180° (mod 360°)
    let i = 0;
    while (i < w.length - 1 && w[i] < an.gain_margin_w_rad_s) i++;
    parts.push(`<circle cx="${a.px(w[i])}" cy="${b.py(ph[i])}" r="3" fill="${C('--ok') || '#3fb950'}"/>`);
  }
  parts.push(`<text x="2" y="10" font-size="9" fill="#a4b1bd">|L| dB (${m0} … ${m1})</text>`,
    `<text x="2" y="${top2 + 10}" font-size="9" fill="#a4b1bd">∠L ° (${p0} … ${p1})</text>`);
  svg.setAttribute('viewBox', `0 0 ${W} ${top2 + H}`);
  svg.innerHTML = parts.join('');
  const gm = an.gain_margin_db === null ? '∞' : `${fmt(an.gain_margin, 2)} (${fmt(an.gain_margin_db, 1)} dB)`;
  const pm = an.phase_margin_deg === null ? '—' : `${fmt(an.phase_margin_deg, 0)}° at ${sig(an.phase_margin_w_rad_s, 3)} rad/s`;
  $('bode-margins').textContent = `GM ${gm} · PM ${pm} · Ms ${fmt(an.sensitivity_peak, 2)} (${an.structure})`;
  svg.setAttribute('aria-label', `Bode plot of the open loop: gain margin ${gm}, phase margin ${pm}`);
  svg.dataset.points = String(w.length);
}

/** Poll the analysis once a second while the page is open. */
export function startAnalysis() {
  const tick = async () => {
    try { draw(await api('GET', '/api/analysis')); } catch (e) { $('bode-margins').textContent = e.message; }
    setTimeout(tick, POLL_MS);
  };
  tick();
}
