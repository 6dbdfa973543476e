/* The state snapshot on the page outside the forms: status bar (run, scenario, controller, time, path,
 * loop health, alarms), the one banner area (open alarms with their Acknowledge buttons, the resume
 * action after a retract or feed hold, the reachability and paper notices: the most severe on top, the
 * others under "+N more"), and the readouts above the charts. */

import { api } from './api.js';
import { $, cssVar as C, setPill } from './dom.js';
import { esc, fmt, sig, signed } from './format.js';
import { ingest } from './history.js';
import { travelUm } from './state.js';

// Most severe first (the server's controller.supervision.overload.SEVERITIES); at one severity alarms come before
// the resume action, and both before the notices of the page's own (reachability, paper mode).
const SEV_RANK = { critical: 0, warning: 1, notice: 2 };
const GROUP = { alarm: 0, recover: 1, reach: 2, paper: 3 };

const MODE_CLASS = { robust: 'pill-ok', paper: 'pill-warn', fixed: 'pill-info', off: 'pill-idle' };
const RUN_CLASS = { running: 'pill-ok', paused: 'pill-idle', finished: 'pill-info', fault: 'pill-bad' };

// An alarm's message without its kind in front of each part ("lagging_loop: a; lagging_loop: b"):
// the banner already names the kind.
function alarmText(a) {
  const pre = (a.kind || '') + ': ';
  return String(a.message || '').split('; ').map((p) => (p.startsWith(pre) ? p.slice(pre.length) : p)).join('; ');
}

// The latest overrun for the health tooltip: how late, at which machine time, how long ago, and how much
// of it the server's garbage collector took.
function lastOverrun(log) {
  if (!Array.isArray(log) || !log.length) return '';
  const e = log[log.length - 1];
  const ago = Math.max(0, Date.now() / 1000 - e.at);
  const gc = Number.isFinite(e.gc_ms) ? `, ${fmt(e.gc_ms, 1)} ms of it garbage collection` : '';
  const ctl = e.controller ? `, controller ${e.controller}` : '';
  return ` (last ${fmt(e.late_ms, 1)} ms late at t = ${fmt(e.t_s, 2)} s, ${fmt(ago, 0)} s ago${gc}${ctl})`;
}

function renderStatusBar(st) {
  setPill($('st-run'), st.run || '—', RUN_CLASS[st.run] || 'pill-warn');
  $('st-scenario').textContent = st.scenario || '—';
  setPill($('st-mode'), st.mode === 'paper' ? 'paper · unmodified' : (st.mode || '—'), MODE_CLASS[st.mode]);
  $('st-mode-label').textContent = st.mode_label || '';
  $('st-mode').title = st.mode_label || '';
  $('st-mode-label').title = st.mode_label || '';
  if (st.mode === 'paper' && st.mode_label) setText($('paper-banner-text'),
    st.mode_label + ' — no plausibility guard, no covariance bound: expect bursts.');
  $('paper-banner').title = 'Paper algorithm, unmodified. ' + $('paper-banner-text').textContent;
  $('st-time').textContent = fmt(st.t_s, 3) + (Number.isFinite(st.duration_s) ? ` / ${fmt(st.duration_s, 2)}` : '') + ' s';
  $('st-x').textContent = fmt(st.x_mm, 2) + ' mm';
  const h = st.health || {};
  const speed = h.speed === null ? 'max' : fmt(h.speed, 2) + '×';
  const lagging = Number.isFinite(h.rtf) && Number.isFinite(h.speed) && st.run === 'running' && h.rtf < 0.9 * h.speed;
  const hEl = $('st-health');
  hEl.textContent = `${fmt(h.rtf, 2)}× / ${speed} · p99 ${fmt(h.lateness_p99_ms, 1)} ms · ${h.overruns ?? '—'} ovr`;
  hEl.style.color = lagging ? C('--warn') : '';
  hEl.title = `real-time factor ${fmt(h.rtf, 3)} (requested ${speed}); tick lateness p50 ${fmt(h.lateness_p50_ms, 2)} ms, ` +
    `p99 ${fmt(h.lateness_p99_ms, 2)} ms; overruns ${h.overruns ?? '—'} ("ovr": ticks of the loop, each 10 ms of ` +
    'machine time, that woke more than one tick late, since the start; the samples due are caught up unless ' +
    'the loop fell more than 100 ms behind)' + lastOverrun(h.last_overruns) +
    (lagging ? ' — the loop is not keeping up' : '');
}

function setText(el, text) { if (el.textContent !== text) el.textContent = text; }

/** Whether the tool is out of the cut or broken: then no reachable force range is claimed. */
export function noCut(st) {
  return !!st.retracted || st.run === 'fault' || (st.faults_detected || []).includes('tool_breakage');
}

const alarmRows = new Map();   // alarm id → its banner row, kept while the alarm is open

function alarmRow(a) {
  let el = alarmRows.get(a.id);
  if (!el) {
    el = document.createElement('div');
    el.dataset.alarmId = String(a.id);
    el.innerHTML = '<span class="sev-tag"></span><span class="banner-text"></span>' +
      `<button type="button" class="btn-ack" data-ack="${esc(String(a.id))}">Acknowledge</button>`;
    alarmRows.set(a.id, el);
  }
  const sev = SEV_RANK[a.severity] !== undefined ? a.severity : 'critical';
  const cls = `banner banner-alarm sev-${sev}`;
  if (el.className !== cls) el.className = cls;
  setText(el.firstChild, sev);
  const text = el.children[1];
  const html = `<strong>${esc(a.kind || 'alarm')}</strong> at ${fmt(a.t_s, 3)} s: ${esc(alarmText(a))}`;
  if (text.dataset.html !== html) { text.innerHTML = html; text.dataset.html = html; text.title = alarmText(a); }
  return el;
}

function recoverItem(st, open) {
  const el = $('recover-banner');
  if (!(st.retracted || st.feed_hold) || st.run === 'fault') return null;
  const sev = st.retracted ? 'critical' : 'warning';
  el.className = `banner banner-recover sev-${sev}`;
  setText(el.firstElementChild, sev);
  const what = st.retracted
    ? `Cut stopped: tool retracted to ${signed(st.slide_um, 0)} µm, adaptation off.`
    : 'Cut stopped: feed held.';
  setText($('recover-text'), what + (open ? ' Acknowledge the alarm first, then resume.' : ' Remove the cause, then resume.'));
  return { sev, group: GROUP.recover, el };
}

/** What the reachability notice says: which limit ends the force range here (st.reachable.limit: the
 * slide's travel, the allowance beyond the planned contour, or the axis's and the slide's travel), who sits
 * at it (the slide alone in `slide` coordination, the Y axis in the hybrid modes) and, in `hybrid+feed`,
 * that the feed override raises the feed to make up the force. */
export function reachNotice(st) {
  const r = st.reachable || {};
  const c = st.coordination || {};
  const ref = st.reference_n;
  const hybrid = !!c.mode && c.mode !== 'slide';
  const above = !(Number.isFinite(ref) && Number.isFinite(r.min_n) && ref < r.min_n);
  const feed = c.mode === 'hybrid+feed' && above;
  const title = `Reference ${fmt(ref, 2)} N cannot be reached here${feed ? ' at the present feed' : ''}.`;
  const where = `the force at x = ${fmt(st.x_mm, 1)} mm (a_p = ${fmt(st.ap_mm, 2)} mm) can only be ` +
    `${fmt(r.min_n, 2)} – ${fmt(r.max_n, 2)} N`;
  const travel = `Within the ±${fmt(travelUm(st), 0)} µm slide travel`;
  const both = 'Within the travel of the Y axis and the slide together';
  if (!above) {   // even fully retracted the tool cuts more than the reference asks
    return { title, text: `${hybrid ? both : travel} ${where} — ${fmt(r.min_n - ref, 2)} N above the ` +
      `reference even fully retracted. The ${hybrid ? 'Y axis' : 'slide'} will sit at its retracted limit, ` +
      'the force above the reference.' };
  }
  const short = Number.isFinite(r.max_n) ? ` — ${fmt(ref - r.max_n, 2)} N short` : '';
  let text;
  if (r.limit === 'allowance') {
    const allow = `${fmt(c.allowance_um, 0)} µm`;
    text = `With the tool at most ${allow} beyond the planned contour (the allowance) ${where}${short} at ` +
      'the allowance. The tool will stop at the allowance' +
      (hybrid ? ', carried there by the Y axis while the slide stays near its centre' : ', the slide held there') +
      ', the force below the reference';
  } else if (r.limit === 'axis') {
    text = `${both} ${where}${short} at the end of their travel. The Y axis will sit at its travel limit, the ` +
      'force below the reference';
  } else {
    text = `${travel} ${where}${short} at full travel. The slide will sit at its travel limit, the force ` +
      'below the reference (as in the paper\'s Fig. 8)';
  }
  if (feed) text += `; the feed override raises the feed (up to ×${fmt(c.feed_max, 2)}) to make up the force`;
  return { title, text: text + '.' };
}

function reachItem(st) {
  const r = st.reachable || {};
  if (r.ok !== false || noCut(st)) return null;
  const { title, text } = reachNotice(st);
  setText($('reach-banner-title'), title);
  setText($('reach-banner-text'), text);
  $('reach-banner').title = `${title} ${text}`;
  return { sev: 'notice', group: GROUP.reach, el: $('reach-banner') };
}

let bannerOrder = '';   // the rows' order last placed: the DOM is only touched when it changes

/** The one banner area: every item sorted most severe first; the first on top, the rest collapsed. */
function renderBanners(st) {
  const alarms = st.alarms || [];
  const open = alarms.filter((a) => !a.acknowledged);
  const items = open.map((a) => ({ sev: a.severity, group: GROUP.alarm, t: a.t_s, el: alarmRow(a) }));
  for (const id of [...alarmRows.keys()]) if (!open.some((a) => a.id === id)) alarmRows.delete(id);
  const rec = recoverItem(st, open.length > 0);
  const reach = reachItem(st);
  const paper = st.mode === 'paper' ? { sev: 'notice', group: GROUP.paper, el: $('paper-banner') } : null;
  for (const it of [rec, reach, paper]) if (it) items.push(it);
  const rank = (it) => SEV_RANK[it.sev] ?? 0;
  items.sort((a, b) => rank(a) - rank(b) || a.group - b.group || (a.t ?? 0) - (b.t ?? 0));
  const order = items.map((it) => it.el.id || it.el.dataset.alarmId).join(',');
  if (order !== bannerOrder) {
    bannerOrder = order;
    const pool = $('banner-pool');
    for (const el of [$('recover-banner'), $('reach-banner'), $('paper-banner')]) {
      const shown = items.some((it) => it.el === el);
      el.hidden = !shown;
      if (!shown) pool.appendChild(el);   // out of the way, and still in the page for its next turn
    }
    $('banner-top').replaceChildren(...items.slice(0, 1).map((it) => it.el));
    $('banner-list').replaceChildren(...items.slice(1).map((it) => it.el));
  }
  const rest = items.slice(1);
  $('banner-more').hidden = rest.length === 0;
  if (rest.length) {
    const counts = Object.keys(SEV_RANK).map((s) => [s, rest.filter((it) => it.sev === s).length])
      .filter(([, n]) => n).map(([s, n]) => `${n} ${s}`).join(', ');
    setText($('banner-more-sum'), `+${rest.length} more (${counts})`);
  } else $('banner-more').open = false;
  $('banners').hidden = items.length === 0 && !$('err-banner').textContent;
  fitSoon();
}

let fitPending = false;
/** fitTopBanner before the next paint: measuring there costs no layout of its own (the page is laid out
 * for the paint anyway), measuring in the middle of the renderers would lay the page out twice a frame. */
function fitSoon() {
  if (fitPending) return;
  fitPending = true;
  requestAnimationFrame(() => { fitPending = false; fitTopBanner(); });
}

/** "Show all" beside the top row while its text does not fit on its one line (or is shown whole). */
function fitTopBanner() {
  const box = $('banners');
  const text = $('banner-top').querySelector('.banner > .banner-text, .banner > span:last-child');
  const expanded = box.classList.contains('expanded');
  const cut = !!text && text.scrollWidth > text.clientWidth + 1;
  const btn = $('banner-expand');
  btn.hidden = !(cut || (expanded && text));
  if (!text && expanded) {
    box.classList.remove('expanded');
    btn.setAttribute('aria-expanded', 'false');
    btn.textContent = 'Show all';
  }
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
}

/** The Acknowledge buttons of the banner area (once, at start): one alarm each, by its id. */
export function wireBanners() {
  $('banner-expand').addEventListener('click', () => {
    const on = $('banners').classList.toggle('expanded');
    const btn = $('banner-expand');
    btn.setAttribute('aria-expanded', String(on));
    btn.textContent = on ? 'Show less' : 'Show all';
  });
  window.addEventListener('resize', fitSoon);
  $('banners').addEventListener('click', async (ev) => {
    const b = ev.target.closest('[data-ack]');
    if (!b) return;
    b.disabled = true;
    const out = $('err-banner');
    try {
      const st = await api('POST', '/api/alarms/ack', { ids: [Number(b.dataset.ack)] });
      out.textContent = '';
      if (st && typeof st === 'object' && 'seq' in st) ingest(st, null);
    } catch (e) {
      out.textContent = `Acknowledge refused: ${e.message}`;
      b.disabled = false;
    }
  });
}

function renderReachability(st) {
  const r = st.reachable || {};
  const ref = st.reference_n;
  const rangeTxt = `${fmt(r.min_n, 2)} – ${fmt(r.max_n, 2)} N`;
  const rh = $('reach-hint');
  const roR = $('ro-reach');
  if (noCut(st)) {   // the tool is out of the cut (or broken): no force range to claim
    rh.textContent = 'reachable here: — (tool out of the cut)';
    rh.style.color = '';
    roR.textContent = '—';
    roR.className = 'ro-v num';
    $('ro-reach-s').textContent = st.retracted ? 'tool retracted: no cut' : 'no cut';
    $('ro-reach-s').style.color = '';
    return;
  }
  rh.textContent = `reachable here: ${rangeTxt}` + (r.ok === false ? ' — NOT reachable' : '');
  rh.style.color = r.ok === false ? C('--bad') : '';
  roR.textContent = rangeTxt;
  roR.className = 'ro-v num ' + (r.ok === false ? 'bad' : 'ok');
  $('ro-reach-s').textContent = r.ok === false ? `ref ${fmt(ref, 2)} N NOT reachable` : `ref ${fmt(ref, 2)} N reachable`;
  $('ro-reach-s').style.color = r.ok === false ? C('--bad') : '';
}

/** Every readout's whole text as its tooltip too (the readouts are laid out to fit; this is the rest). */
function titleReadouts() {
  for (const el of document.querySelectorAll('.readout .ro-v, .readout .ro-s')) {
    const t = el.textContent + (el.dataset.more ? ` · ${el.dataset.more}` : '');
    if (el.title !== t) el.title = t;
  }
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
  $('ro-cut-s').dataset.more = Number.isFinite(st.ae_mm) ? `width of cut aₑ ${fmt(st.ae_mm, 3)} mm` : '';
}

/** Every status element from a state snapshot. */
export function renderStatus(st) {
  renderStatusBar(st);
  renderAlarms(st);
  renderBanners(st);
  renderReachability(st);
  renderReadouts(st);
  titleReadouts();
}
