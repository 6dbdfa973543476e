/* The state snapshot on the page outside the forms: status bar (run, scenario, controller, time, path,
 * loop health, alarms), the paper / reachability / alarm banners, and the readouts above the charts. */

import { $, cssVar as C, setPill } from './dom.js';
import { esc, fmt, sig, signed } from './format.js';
import { travelUm } from './state.js';

const MODE_CLASS = { robust: 'pill-ok', paper: 'pill-warn', fixed: 'pill-info', off: 'pill-idle' };
const RUN_CLASS = { running: 'pill-ok', paused: 'pill-idle', finished: 'pill-info', fault: 'pill-bad' };

// An alarm's message without its kind in front of each part ("lagging_loop: a; lagging_loop: b"):
// the banner already names the kind.
function alarmText(a) {
  const pre = (a.kind || '') + ': ';
  return String(a.message || '').split('; ').map((p) => (p.startsWith(pre) ? p.slice(pre.length) : p)).join('; ');
}

// The latest overrun for the health tooltip: how late, at which machine time, how long ago.
function lastOverrun(log) {
  if (!Array.isArray(log) || !log.length) return '';
  const e = log[log.length - 1];
  const ago = Math.max(0, Date.now() / 1000 - e.at);
  return ` (last ${fmt(e.late_ms, 1)} ms late at t = ${fmt(e.t_s, 2)} s, ${fmt(ago, 0)} s ago)`;
}

function renderStatusBar(st) {
  setPill($('st-run'), st.run || '—', RUN_CLASS[st.run] || 'pill-warn');
  $('st-scenario').textContent = st.scenario || '—';
  setPill($('st-mode'), st.mode === 'paper' ? 'paper · unmodified' : (st.mode || '—'), MODE_CLASS[st.mode]);
  $('st-mode-label').textContent = st.mode_label || '';
  $('st-mode').title = st.mode_label || '';
  $('paper-banner').hidden = st.mode !== 'paper';
  if (st.mode === 'paper' && st.mode_label) $('paper-banner-text').textContent =
    st.mode_label + ' — no plausibility guard, no covariance bound: expect bursts.';
  $('st-time').textContent = fmt(st.t_s, 3) + (Number.isFinite(st.duration_s) ? ` / ${fmt(st.duration_s, 2)}` : '') + ' s';
  $('st-x').textContent = fmt(st.x_mm, 2) + ' mm';
  const h = st.health || {};
  const speed = h.speed === null ? 'max' : fmt(h.speed, 2) + '×';
  const lagging = Number.isFinite(h.rtf) && Number.isFinite(h.speed) && st.run === 'running' && h.rtf < 0.9 * h.speed;
  const hEl = $('st-health');
  hEl.textContent = `${fmt(h.rtf, 2)}× / ${speed} · p99 ${fmt(h.lateness_p99_ms, 1)} ms · ${h.overruns ?? '—'} ovr`;
  hEl.style.color = lagging ? C('--warn') : '';
  hEl.title = `real-time factor ${fmt(h.rtf, 3)} (requested ${speed}); tick lateness p50 ${fmt(h.lateness_p50_ms, 2)} ms, ` +
    `p99 ${fmt(h.lateness_p99_ms, 2)} ms; overruns ${h.overruns ?? '—'}` + lastOverrun(h.last_overruns) +
    (lagging ? ' — the loop is not keeping up' : '');
}

function renderAlarms(st) {
  const alarms = st.alarms || [];
  const open = alarms.filter((a) => !a.acknowledged);
  const aEl = $('st-alarms');
  if (!alarms.length) { aEl.textContent = 'none'; aEl.style.color = ''; }
  else {
    aEl.textContent = `${open.length} open / ${alarms.length}`;
    aEl.style.color = open.length ? C('--bad') : '';
  }
  const ab = $('alarm-banner');
  if (open.length) {
    ab.hidden = false;
    ab.innerHTML = open.slice(-3).map((a) =>
      `<span><strong>${esc(a.kind || 'alarm')}</strong> at ${fmt(a.t_s, 3)} s: ${esc(alarmText(a))}</span>`).join('');
  } else ab.hidden = true;
}

function renderReachability(st) {
  const r = st.reachable || {};
  const ref = st.reference_n;
  const rb = $('reach-banner');
  const rangeTxt = `${fmt(r.min_n, 2)} – ${fmt(r.max_n, 2)} N`;
  if (r.ok === false) {
    rb.hidden = false;
    const above = Number.isFinite(ref) && Number.isFinite(r.max_n) && ref > r.max_n;
    $('reach-banner-title').textContent = `Reference ${fmt(ref, 2)} N cannot be reached here.`;
    $('reach-banner-text').textContent =
      `Within the ±${fmt(travelUm(st), 0)} µm slide travel the force at x = ${fmt(st.x_mm, 1)} mm ` +
      `(a_p = ${fmt(st.ap_mm, 2)} mm) can only be ${rangeTxt}` +
      (above ? ` — ${fmt(ref - r.max_n, 2)} N short at full travel` : '') +
      '. The slide will sit at its travel limit, the force below the reference (as in the paper\'s Fig. 8).';
  } else rb.hidden = true;
  const rh = $('reach-hint');
  rh.textContent = `reachable here: ${rangeTxt}` + (r.ok === false ? ' — NOT reachable' : '');
  rh.style.color = r.ok === false ? C('--bad') : '';
  const roR = $('ro-reach');
  roR.textContent = rangeTxt;
  roR.className = 'ro-v num ' + (r.ok === false ? 'bad' : 'ok');
  $('ro-reach-s').textContent = r.ok === false ? `ref ${fmt(ref, 2)} N NOT reachable` : `ref ${fmt(ref, 2)} N reachable`;
  $('ro-reach-s').style.color = r.ok === false ? C('--bad') : '';
}

function renderReadouts(st) {
  const ref = st.reference_n;
  const err = Number.isFinite(st.force_n) && Number.isFinite(ref) ? st.force_n - ref : NaN;
  $('ro-force').textContent = fmt(st.force_n, 2) + ' N';
  $('ro-force-s').textContent = `error ${Number.isFinite(err) ? signed(err, 2) : '—'} N`;
  const roS = $('ro-slide');
  roS.textContent = `${signed(st.slide_um, 1)} µm`;
  roS.className = 'ro-v num ' + (st.saturated ? 'bad' : '');
  $('ro-slide-s').textContent = st.saturated ? 'SATURATED' : `cmd ${signed(st.command_um, 1)} µm`;
  $('ro-slide-s').style.color = st.saturated ? C('--bad') : '';
  $('ro-cut').textContent = `aₚ ${fmt(st.ap_mm, 2)} mm`;
  $('ro-cut-s').textContent = `${fmt(st.spindle_rpm, 0)} rpm · ${sig(st.feed_mm_s, 3)} mm/s`;
  $('ro-cut-s').title = Number.isFinite(st.ae_mm) ? `width of cut aₑ ${fmt(st.ae_mm, 3)} mm` : '';
}

/** Every status element from a state snapshot. */
export function renderStatus(st) {
  renderStatusBar(st);
  renderAlarms(st);
  renderReachability(st);
  renderReadouts(st);
}
