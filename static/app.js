/* millforce operator dashboard.
 *
 * Talks to the server only over HTTP and the telemetry WebSocket (docs/api.md). Charts are uPlot, served by
 * the server from the installed `uplot-python` package at /vendor/uplot/. Everything the page keeps is
 * exposed as `window.millforce` so that tests and curious engineers can look inside.
 */
(function () {
  'use strict';

  const TS = 0.0002;                 // controller sample time, s (5 kHz)
  const KEEP_S = 60;                 // chart history kept in the browser, s (the server keeps 60 s too)
  const REDRAW_MS = 100;             // chart redraw period
  const STARVED_MS = 450;            // longest time without a redraw when animation frames are starved
  const EVENTS_MS = 600;             // event poll period
  const POLL_MS = 300;               // telemetry poll period while the socket is down
  const MAX_POINTS = 1600;           // points per series handed to uPlot (about 2 per pixel; stride above)
  const MAX_EVENTS = 3000;           // events kept in memory
  const MAX_EVENT_ROWS = 400;        // rows in the event list
  const EVENT_PAGE = 1500;           // events asked for per poll

  const $ = (id) => document.getElementById(id);
  const PNAMES = ['a1', 'a2', 'b0', 'b1'];
  const css = getComputedStyle(document.documentElement);
  const C = (name) => css.getPropertyValue(name).trim();

  const mf = window.millforce = {
    state: null,
    charts: {},
    scenarios: [],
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

  /* ───────────────────────────── formatting ───────────────────────────── */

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
  function fmt(v, digits) {
    if (v === null || v === undefined || !Number.isFinite(v)) return '—';
    return v.toFixed(digits);
  }
  function sig(v, n = 5) {
    if (v === null || v === undefined || !Number.isFinite(v)) return '—';
    if (v === 0) return '0';
    const a = Math.abs(v);
    if (a >= 1e5 || a < 1e-3) return v.toExponential(n - 1);
    return String(Number(v.toPrecision(n)));
  }
  function plain(v) {      // value for an <input>: short but exact enough
    if (v === null || v === undefined || !Number.isFinite(v)) return '';
    return String(Number(v.toPrecision(8)));
  }
  function signed(v, digits) {
    if (!Number.isFinite(v)) return '—';
    return (v > 0 ? '+' : '') + v.toFixed(digits);
  }
  function esc(s) {
    return String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
  }

  /* ───────────────────────────── HTTP ───────────────────────────── */

  class ServerError extends Error {
    constructor(status, text) { super(text); this.status = status; }
  }

  function errorText(status, body) {
    // FastAPI/pydantic: {"detail": [{"loc": [...], "msg": "..."}]}; ours: {"detail": "..."} or {"error": ...}
    if (body && typeof body === 'object') {
      const d = body.detail !== undefined ? body.detail : (body.error !== undefined ? body.error : body.message);
      if (typeof d === 'string') return d;
      if (Array.isArray(d)) {
        return d.map((e) => {
          if (typeof e === 'string') return e;
          const loc = e.field || (Array.isArray(e.loc) ? e.loc.filter((p) => p !== 'body' && p !== 'query').join('.') : '');
          const allowed = e.allowed && !String(e.message || '').includes(e.allowed) ? ` (allowed ${e.allowed})` : '';
          return (loc ? loc + ': ' : '') + (e.message || e.msg || JSON.stringify(e)) + allowed;
        }).join('\n');
      }
      if (d && typeof d === 'object') {
        const f = d.field ? d.field + ': ' : '';
        return f + (d.message || d.msg || d.allowed || JSON.stringify(d));
      }
      return JSON.stringify(body);
    }
    return body ? String(body) : 'HTTP ' + status;
  }

  async function api(method, path, body) {
    const init = { method, headers: {} };
    if (body !== undefined) {
      init.headers['Content-Type'] = 'application/json';
      init.body = JSON.stringify(body);
    }
    const r = await fetch(path, init);
    const text = await r.text();
    let data = null;
    try { data = text ? JSON.parse(text) : null; } catch (e) { data = text; }
    if (!r.ok) throw new ServerError(r.status, errorText(r.status, data));
    return data;
  }

  /* ───────────────────────────── buffers ───────────────────────────── */

  function emptyBuffers() {
    return {
      lastSeq: -Infinity,
      // per sample (decimated by the server)
      t: [], ref: [], force: [], rmin: [], rmax: [], cmd: [], slide: [], sat: [], limP: [], limN: [],
      // per frame (about 30 Hz): both estimators, from the state
      et: [], act: [], th: [[[], [], [], []], [[], [], [], []]], tr: [[], []],
    };
  }
  mf.buffers = emptyBuffers();

  function clearHistory() {
    mf.buffers = emptyBuffers();
    mf.resets = [];
  }

  function lowerBound(arr, v) {
    let lo = 0, hi = arr.length;
    while (lo < hi) { const m = (lo + hi) >> 1; if (arr[m] < v) lo = m + 1; else hi = m; }
    return lo;
  }

  function trimFront(b) {
    const n = b.t.length;
    if (n) {
      const i = lowerBound(b.t, b.t[n - 1] - KEEP_S);
      if (i > 500) for (const k of ['t', 'ref', 'force', 'rmin', 'rmax', 'cmd', 'slide', 'sat', 'limP', 'limN']) b[k].splice(0, i);
    }
    const m = b.et.length;
    if (m) {
      const j = lowerBound(b.et, b.et[m - 1] - KEEP_S);
      if (j > 100) {
        b.et.splice(0, j); b.act.splice(0, j);
        for (const e of b.th) for (const a of e) a.splice(0, j);
        for (const a of b.tr) a.splice(0, j);
      }
    }
    if (mf.resets.length) {
      const last = Math.max(n ? b.t[n - 1] : 0, m ? b.et[m - 1] : 0);
      const k = mf.resets.findIndex((r) => r.t >= last - KEEP_S);
      if (k > 0) mf.resets.splice(0, k);
    }
  }

  function num(v) { return (v === null || v === undefined || !Number.isFinite(v)) ? null : v; }

  function appendSamples(samples, st, withEstimates) {
    if (!samples) return;
    const b = mf.buffers;
    const t = samples.t_s || [];
    const seq = samples.seq || null;
    const col = (name, i) => (samples[name] ? samples[name][i] : undefined);
    const lim = st ? ((st.tuning && st.tuning.travel_um) || st.travel_um || 200) : 200;
    const perEst = Array.isArray(samples.theta0_a1) && Array.isArray(samples.theta1_a1);
    if (t.length) mf.estFromSamples = perEst;
    // the ring holds the samples of earlier runs too (seq goes on across resets and scenario loads):
    // the charts show the state's run only
    const runId = st && Number.isInteger(st.run_id) ? st.run_id : null;
    for (let i = 0; i < t.length; i++) {
      const key = seq ? seq[i] : Math.round(t[i] / TS);
      if (key <= b.lastSeq) continue;
      const r = col('run_id', i);
      if (runId !== null && Number.isInteger(r) && r !== runId) continue;
      b.lastSeq = key;
      b.t.push(t[i]);
      b.ref.push(num(col('reference_n', i) ?? (st && st.reference_n)));
      b.force.push(num(col('force_n', i)));
      const rmin = col('reach_min_n', i), rmax = col('reach_max_n', i);
      b.rmin.push(num(rmin !== undefined ? rmin : st && st.reachable && st.reachable.min_n));
      b.rmax.push(num(rmax !== undefined ? rmax : st && st.reachable && st.reachable.max_n));
      b.cmd.push(num(col('command_um', i)));
      b.slide.push(num(col('slide_um', i)));
      b.sat.push(col('saturated', i) ? 1 : 0);
      b.limP.push(lim);
      b.limN.push(-lim);
      const a = col('active', i);
      if (perEst) {
        // both estimators in every sample (theta0_a1 … theta1_b1, trace_p0, trace_p1)
        b.et.push(t[i]);
        b.act.push(a === 0 || a === 1 ? a : null);
        for (let e = 0; e < 2; e++) {
          for (let p = 0; p < 4; p++) b.th[e][p].push(num(col(`theta${e}_${PNAMES[p]}`, i)));
          const tp = num(col('trace_p' + e, i));
          b.tr[e].push(tp !== null && tp > 0 ? tp : null);
        }
      } else if (withEstimates && (a === 0 || a === 1) && col('theta_a1', i) !== undefined &&
          !(b.et.length && t[i] <= b.et[b.et.length - 1])) {
        // only the active estimator's θ and trace P in the samples (backfill, polling)
        b.et.push(t[i]);
        b.act.push(a);
        const names = ['theta_a1', 'theta_a2', 'theta_b0', 'theta_b1'];
        for (let p = 0; p < 4; p++) {
          b.th[a][p].push(num(col(names[p], i)));
          b.th[1 - a][p].push(null);
        }
        const tp = num(col('trace_p', i));
        b.tr[a].push(tp !== null && tp > 0 ? tp : null);
        b.tr[1 - a].push(null);
      }
    }
  }

  function appendFrameState(st) {
    if (mf.estFromSamples) return;        // the samples already carry both estimators at full rate
    const b = mf.buffers;
    const t = st.t_s;
    if (!Number.isFinite(t)) return;
    const m = b.et.length;
    if (m && t < b.et[m - 1]) return;
    const same = m && t === b.et[m - 1];     // a sample at this time came first: complete it with both estimators
    const put = (arr, v) => { if (same) arr[arr.length - 1] = v; else arr.push(v); };
    put(b.et, t);
    put(b.act, Number.isInteger(st.active) ? st.active : null);
    for (let e = 0; e < 2; e++) {
      const est = st.estimators && st.estimators[e];
      for (let p = 0; p < 4; p++) put(b.th[e][p], est && est.theta ? num(est.theta[p]) : null);
      const tp = est ? num(est.trace_p) : null;
      put(b.tr[e], tp !== null && tp > 0 ? tp : null);
    }
  }

  // a new run (reset, scenario load) starts the machine clock again: drop the old history
  function detectRestart(st) {
    const b = mf.buffers;
    const prev = mf.state;
    if (!prev) return;
    if (st.run_id !== undefined && prev.run_id !== undefined) {
      if (st.run_id !== prev.run_id) clearHistory();
      return;
    }
    // without run ids: the clock went back (the state snapshot may trail the newest samples a little)
    const seqBack = Number.isFinite(st.seq) && Number.isFinite(b.lastSeq) && st.seq < b.lastSeq - 5000;
    if (seqBack || st.scenario !== prev.scenario) clearHistory();
  }

  function ingest(st, samples, withEstimates) {
    if (st) detectRestart(st);
    appendSamples(samples, st || mf.state, withEstimates);
    if (st) {
      appendFrameState(st);
      applyState(st);
    }
    trimFront(mf.buffers);
  }

  /* ───────────────────────────── charts ───────────────────────────── */

  const GRID = 'rgba(230, 237, 243, 0.08)';
  function axis(extra) {
    return Object.assign({
      stroke: C('--muted'),
      grid: { stroke: GRID, width: 1 },
      ticks: { stroke: GRID, width: 1, size: 4 },
      font: '11px system-ui, sans-serif',
      size: 60,
      space: 22,
    }, extra || {});
  }
  const xAxis = () => axis({ size: 30, space: 60, values: (u, vals) => vals.map((v) => v.toFixed(v % 1 === 0 ? 0 : 2) + ' s') });
  // label whole decades only, and thin them to about five labels
  function logLabels(u, vals) {
    const dec = vals.map((v) => (v > 0 && Math.abs(Math.log10(v) - Math.round(Math.log10(v))) < 1e-9 ? Math.round(Math.log10(v)) : null));
    const n = dec.filter((d) => d !== null).length;
    const k = Math.max(1, Math.ceil(n / 5));
    return dec.map((d) => (d === null || d % k !== 0 ? '' : '1e' + d));
  }
  const unitVal = (unit, d) => (u, v) => (v === null || v === undefined ? '—' : v.toFixed(d) + ' ' + unit);
  const xSeries = () => ({ label: 't', value: (u, v) => (v == null ? '—' : v.toFixed(3) + ' s') });

  function shadeRuns(u, flags, colour, top, height) {
    // fill x-runs where flags[i] is truthy (flags aligned with u.data[0])
    const x = u.data[0];
    if (!flags || !x.length) return;
    const ctx = u.ctx;
    const { left, width } = u.bbox;
    ctx.save();
    ctx.fillStyle = colour;
    let i = 0;
    while (i < x.length) {
      if (!flags[i]) { i++; continue; }
      let j = i;
      while (j + 1 < x.length && flags[j + 1]) j++;
      const x0 = Math.max(left, u.valToPos(x[i], 'x', true));
      const x1 = Math.min(left + width, u.valToPos(x[Math.min(j + 1, x.length - 1)], 'x', true));
      if (x1 > x0) ctx.fillRect(x0, top, Math.max(1, x1 - x0), height);
      i = j + 1;
    }
    ctx.restore();
  }

  function estColour(e) { return e === 0 ? C('--e0') : e === 1 ? C('--e1') : C('--muted'); }

  function drawResetTicks(u) {
    const ctx = u.ctx;
    const { left, top, width } = u.bbox;
    const xs = u.scales.x;
    if (xs.min == null) return;
    const h = 9 * devicePixelRatio;
    ctx.save();
    ctx.lineWidth = 1.5 * devicePixelRatio;
    for (const r of mf.resets) {
      if (r.t < xs.min || r.t > xs.max) continue;
      const x = u.valToPos(r.t, 'x', true);
      if (x < left || x > left + width) continue;
      ctx.strokeStyle = estColour(r.est);
      ctx.beginPath();
      const y0 = r.est === 1 ? top + h : top;
      ctx.moveTo(x, y0); ctx.lineTo(x, y0 + h);
      ctx.stroke();
    }
    ctx.restore();
  }

  function drawActiveStrip(u) {
    const act = u._act;
    if (!act) return;
    const { top, height } = u.bbox;
    const h = 5 * devicePixelRatio;
    shadeRuns(u, act.map((a) => a === 0), C('--e0'), top + height - h, h);
    shadeRuns(u, act.map((a) => a === 1), C('--e1'), top + height - h, h);
  }

  function makeCharts() {
    const common = (extra) => Object.assign({
      width: 600, height: 160,
      scales: { x: { time: false } },
      cursor: { sync: { key: 'millforce' }, drag: { x: true, y: false } },
      legend: { live: true },
      hooks: { setScale: [syncZoom] },
    }, extra);

    const force = new uPlot(common({
      series: [
        xSeries(),
        { label: 'F ref', stroke: C('--ref'), width: 2, dash: [7, 4], value: unitVal('N', 2) },
        { label: 'F', stroke: C('--force'), width: 1.5, value: unitVal('N', 2) },
        { label: 'reach max', stroke: 'rgba(86, 211, 100, 0.75)', width: 1, value: unitVal('N', 2) },
        { label: 'reach min', stroke: 'rgba(86, 211, 100, 0.75)', width: 1, value: unitVal('N', 2) },
      ],
      bands: [{ series: [3, 4], fill: C('--band') }],
      axes: [xAxis(), axis({ values: (u, vals) => vals.map((v) => sig(v, 3) + ' N') })],
      hooks: {
        setScale: [syncZoom],
        drawClear: [(u) => shadeRuns(u, u._sat, 'rgba(255, 123, 114, 0.13)', u.bbox.top, u.bbox.height)],
      },
    }), [[], [], [], [], []], $('ch-force'));

    const slide = new uPlot(common({
      series: [
        xSeries(),
        { label: 'command', stroke: C('--cmd'), width: 1.5, value: unitVal('µm', 1) },
        { label: 'actual', stroke: C('--act'), width: 1.5, value: unitVal('µm', 1) },
        { label: '+limit', stroke: C('--limit'), width: 1, dash: [4, 4], value: unitVal('µm', 0) },
        { label: '−limit', stroke: C('--limit'), width: 1, dash: [4, 4], value: unitVal('µm', 0) },
      ],
      scales: {
        x: { time: false },
        y: {
          range: (u, lo, hi) => {
            const t = (mf.state && mf.state.travel_um) || 200;
            const m = Math.max(t * 1.12, Math.abs(lo || 0), Math.abs(hi || 0));
            return [-m, m];
          },
        },
      },
      axes: [xAxis(), axis({ values: (u, vals) => vals.map((v) => v.toFixed(0) + ' µm') })],
      hooks: {
        setScale: [syncZoom],
        drawClear: [(u) => shadeRuns(u, u._sat, 'rgba(255, 123, 114, 0.13)', u.bbox.top, u.bbox.height)],
      },
    }), [[], [], [], [], []], $('ch-slide'));

    const PC = ['#7ee787', '#39c5cf', '#d2a8ff', '#ff9bce'];
    const PN = ['a1', 'a2', 'b0', 'b1'];
    const thSeries = [xSeries()];
    for (let e = 0; e < 2; e++) {
      for (let p = 0; p < 4; p++) {
        thSeries.push({
          label: PN[p] + ' E' + e, stroke: PC[p], width: e === 0 ? 1.6 : 1.3, dash: e === 0 ? undefined : [5, 3],
          scale: p < 2 ? 'a' : 'b', spanGaps: true, value: (u, v) => (v == null ? '—' : sig(v, 4)),
        });
      }
    }
    const theta = new uPlot(common({
      series: thSeries,
      scales: { x: { time: false }, a: {}, b: {} },
      axes: [
        xAxis(),
        axis({ scale: 'a', values: (u, vals) => vals.map((v) => sig(v, 3)), label: 'a1, a2', labelSize: 14,
               labelFont: '11px system-ui, sans-serif' }),
        axis({ scale: 'b', side: 1, grid: { show: false }, values: (u, vals) => vals.map((v) => sig(v, 3)),
               label: 'b0, b1', labelSize: 14, labelFont: '11px system-ui, sans-serif' }),
      ],
      hooks: { setScale: [syncZoom], draw: [drawActiveStrip, drawResetTicks] },
    }), [[], [], [], [], [], [], [], [], []], $('ch-theta'));

    const tracep = new uPlot(common({
      series: [
        xSeries(),
        { label: 'trace P E0', stroke: C('--e0'), width: 1.6, spanGaps: true, value: (u, v) => (v == null ? '—' : v.toExponential(2)) },
        { label: 'trace P E1', stroke: C('--e1'), width: 1.3, dash: [5, 3], spanGaps: true, value: (u, v) => (v == null ? '—' : v.toExponential(2)) },
      ],
      scales: { x: { time: false }, y: { distr: 3, log: 10 } },
      axes: [xAxis(), axis({ space: 16, values: logLabels })],
      hooks: { setScale: [syncZoom], draw: [drawResetTicks] },
    }), [[], [], []], $('ch-tracep'));

    mf.charts = { force, slide, theta, tracep };
    sizeCharts();
    new ResizeObserver(() => sizeCharts()).observe(document.querySelector('.chart-grid'));
  }

  const WEIGHT = { force: 1.35, slide: 1.0, theta: 1.1, tracep: 0.8 };
  function sizeCharts() {
    const grid = document.querySelector('.chart-grid');
    const twoCols = getComputedStyle(grid).gridTemplateColumns.split(' ').length > 1;
    const top = grid.getBoundingClientRect().top + window.scrollY;
    const avail = Math.max(400, window.innerHeight - top - 14);
    // per chart: caption ~18 px, legend ~20 px (theta: two lines), card padding ~8 px
    const chrome = twoCols ? 2 * 50 : 4 * 48 + 18;
    const plot = avail - chrome;
    for (const [name, u] of Object.entries(mf.charts)) {
      const el = $('ch-' + name);
      const share = twoCols ? 0.5 : WEIGHT[name] / 4.25;
      const h = Math.round(Math.max(twoCols ? 180 : 112, Math.min(360, plot * share)) + 20);
      const w = Math.max(200, Math.floor(el.clientWidth));
      if (u.width !== w || u.height !== h) u.setSize({ width: w, height: h });
    }
  }

  let syncing = false;
  function syncZoom(u, key) {
    // while the charts are paused, a drag-zoom on one chart zooms all of them
    if (key !== 'x' || syncing || !mf.frozen) return;
    syncing = true;
    const { min, max } = u.scales.x;
    for (const c of Object.values(mf.charts)) if (c !== u) c.setScale('x', { min, max });
    syncing = false;
  }

  function slice(arrs, i0, stride) {
    if (stride <= 1) return arrs.map((a) => a.slice(i0));
    return arrs.map((a) => {
      const out = [];
      for (let i = i0; i < a.length; i += stride) out.push(a[i]);
      return out;
    });
  }

  function xRange() {
    const b = mf.buffers;
    const last = Math.max(b.t.length ? b.t[b.t.length - 1] : -Infinity, b.et.length ? b.et[b.et.length - 1] : -Infinity);
    if (!Number.isFinite(last)) return null;
    const first = Math.min(b.t.length ? b.t[0] : Infinity, b.et.length ? b.et[0] : Infinity);
    // a finite scenario shorter than the window is shown whole
    const dur = mf.state && Number.isFinite(mf.state.duration_s) && mf.state.duration_s > 0 ? mf.state.duration_s : Infinity;
    const w = Math.min(mf.windowS, dur);
    const lo = Math.max(first, last - w);
    return { min: lo, max: lo + w };
  }

  function redraw() {
    const t0 = performance.now();
    try { draw(); } finally { mf.drawMs = 0.8 * (mf.drawMs || 0) + 0.2 * (performance.now() - t0); }
  }
  function draw() {
    if (mf.frozen || !mf.charts.force) return;
    const b = mf.buffers;
    const xr = xRange();
    if (!xr) return;
    syncing = true;
    try {
      const i0 = lowerBound(b.t, xr.min);
      const stride = Math.max(1, Math.ceil((b.t.length - i0) / MAX_POINTS));
      const [t, ref, force, rmax, rmin, cmd, slide, limP, limN, sat] =
        slice([b.t, b.ref, b.force, b.rmax, b.rmin, b.cmd, b.slide, b.limP, b.limN, b.sat], i0, stride);
      const cf = mf.charts.force, cs = mf.charts.slide;
      cf._sat = sat; cs._sat = sat;
      cf.setData([t, ref, force, rmax, rmin], false);
      cf.setScale('x', xr);
      cs.setData([t, cmd, slide, limP, limN], false);
      cs.setScale('x', xr);

      const j0 = lowerBound(b.et, xr.min);
      const js = Math.max(1, Math.ceil((b.et.length - j0) / MAX_POINTS));
      const est = slice([b.et, b.act, ...b.th[0], ...b.th[1], b.tr[0], b.tr[1]], j0, js);
      const th = mf.charts.theta;
      th._act = est[1];
      th.setData([est[0], ...est.slice(2, 10)], false);
      th.setScale('x', xr);
      const tp = mf.charts.tracep;
      tp.setData([est[0], est[10], est[11]], false);
      tp.setScale('x', xr);
    } finally {
      syncing = false;
    }
  }

  /* ───────────────────────────── state → page ───────────────────────────── */

  const MODE_CLASS = { robust: 'pill-ok', paper: 'pill-warn', fixed: 'pill-info', off: 'pill-idle' };
  const RUN_CLASS = { running: 'pill-ok', paused: 'pill-idle', finished: 'pill-info', fault: 'pill-bad' };

  function setPill(el, text, cls) {
    el.textContent = text;
    el.className = 'pill ' + (cls || 'pill-idle');
  }

  function applyState(st) {
    mf.state = st;
    // status bar
    setPill($('st-run'), st.run || '—', RUN_CLASS[st.run] || 'pill-warn');
    $('st-scenario').textContent = st.scenario || '—';
    setPill($('st-mode'), st.mode === 'paper' ? 'paper · unmodified' : (st.mode || '—'), MODE_CLASS[st.mode]);
    $('st-mode-label').textContent = st.mode_label || '';
    $('st-mode').title = st.mode_label || '';
    $('mode-now').textContent = st.mode_label ? 'now: ' + st.mode_label : '';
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

    // alarms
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

    // reachability
    const r = st.reachable || {};
    const ref = st.reference_n;
    const rb = $('reach-banner');
    const rangeTxt = `${fmt(r.min_n, 2)} – ${fmt(r.max_n, 2)} N`;
    if (r.ok === false) {
      rb.hidden = false;
      const above = Number.isFinite(ref) && Number.isFinite(r.max_n) && ref > r.max_n;
      const lim = (st.tuning && st.tuning.travel_um) || st.travel_um || 200;
      $('reach-banner-title').textContent = `Reference ${fmt(ref, 2)} N cannot be reached here.`;
      $('reach-banner-text').textContent =
        `Within the ±${fmt(lim, 0)} µm slide travel the force at x = ${fmt(st.x_mm, 1)} mm ` +
        `(a_p = ${fmt(st.ap_mm, 2)} mm) can only be ${rangeTxt}` +
        (above ? ` — ${fmt(ref - r.max_n, 2)} N short at full travel` : '') +
        '. The slide will sit at its travel limit, the force below the reference (as in the paper\'s Fig. 8).';
    } else rb.hidden = true;
    const rh = $('reach-hint');
    rh.textContent = `reachable here: ${rangeTxt}` + (r.ok === false ? ' — NOT reachable' : '');
    rh.style.color = r.ok === false ? C('--bad') : '';

    // readouts
    const err = Number.isFinite(st.force_n) && Number.isFinite(ref) ? st.force_n - ref : NaN;
    $('ro-force').textContent = fmt(st.force_n, 2) + ' N';
    $('ro-force-s').textContent = `error ${Number.isFinite(err) ? signed(err, 2) : '—'} N`;
    const roR = $('ro-reach');
    roR.textContent = rangeTxt;
    roR.className = 'ro-v num ' + (r.ok === false ? 'bad' : 'ok');
    $('ro-reach-s').textContent = r.ok === false ? `ref ${fmt(ref, 2)} N NOT reachable` : `ref ${fmt(ref, 2)} N reachable`;
    $('ro-reach-s').style.color = r.ok === false ? C('--bad') : '';
    const lim = (st.tuning && st.tuning.travel_um) || st.travel_um || 200;
    const roS = $('ro-slide');
    roS.textContent = `${signed(st.slide_um, 1)} µm`;
    roS.className = 'ro-v num ' + (st.saturated ? 'bad' : '');
    $('ro-slide-s').textContent = st.saturated ? 'SATURATED' : `cmd ${signed(st.command_um, 1)} µm`;
    $('ro-slide-s').style.color = st.saturated ? C('--bad') : '';
    $('ro-cut').textContent = `aₚ ${fmt(st.ap_mm, 2)} mm`;
    $('ro-cut-s').textContent = `${fmt(st.spindle_rpm, 0)} rpm · ${sig(st.feed_mm_s, 3)} mm/s`;
    $('ro-cut-s').title = Number.isFinite(st.ae_mm) ? `width of cut aₑ ${fmt(st.ae_mm, 3)} mm` : '';

    syncControls(st);
    renderDesign(st);
    const resume = st.run === 'paused' && st.seq > 0;
    const bs = $('btn-start');
    bs.textContent = resume ? 'Resume' : (st.run === 'finished' ? 'Restart' : 'Start');
    bs.dataset.action = resume ? 'resume' : 'start';
    bs.disabled = st.run === 'running' || st.run === 'fault';
    bs.title = st.run === 'fault' ? 'the loop is in fault: reset first' : '';
    $('btn-pause').disabled = st.run !== 'running';
    $('btn-step').disabled = st.run === 'finished' || st.run === 'fault';
  }

  /* ───────────────────────────── design panel ───────────────────────────── */

  function zplaneSvg(svg, vb, poles, desired, labelOne) {
    const s = vb.w;
    const mk = s * 0.035;
    const sw = 'vector-effect="non-scaling-stroke"';
    const parts = [];
    parts.push(`<line x1="${vb.x}" y1="0" x2="${vb.x + s}" y2="0" stroke="#3d4a57" stroke-width="1" ${sw}/>`);
    parts.push(`<line x1="0" y1="${vb.y}" x2="0" y2="${vb.y + s}" stroke="#3d4a57" stroke-width="1" ${sw}/>`);
    parts.push(`<circle cx="0" cy="0" r="1" fill="none" stroke="#8b98a5" stroke-width="1.2" ${sw}/>`);
    if (labelOne) {
      parts.push(`<line x1="1" y1="${-mk * 1.5}" x2="1" y2="${mk * 1.5}" stroke="#e6edf3" stroke-width="1" ${sw}/>`);
      parts.push(`<text x="1" y="${mk * 4}" font-size="${mk * 3}" fill="#a4b1bd" text-anchor="middle">1</text>`);
    }
    for (const [re, im] of desired) {
      parts.push(`<circle cx="${re}" cy="${-im}" r="${mk * 1.3}" fill="none" stroke="${C('--ok')}" stroke-width="1.8" ${sw}/>`);
    }
    const groups = new Map();
    for (const [re, im] of poles) {
      const k = re.toFixed(5) + ',' + im.toFixed(5);
      const g = groups.get(k);
      if (g) g.n++; else groups.set(k, { re, im, n: 1 });
    }
    for (const { re, im, n } of groups.values()) {
      const y = -im;
      if (re < vb.x - mk || re > vb.x + s + mk || y < vb.y - mk || y > vb.y + s + mk) continue;
      parts.push(`<path d="M${re - mk} ${y - mk}L${re + mk} ${y + mk}M${re - mk} ${y + mk}L${re + mk} ${y - mk}" ` +
        `stroke="${C('--e1')}" stroke-width="1.8" ${sw}/>`);
      if (n > 1) parts.push(`<text x="${re + mk * 1.4}" y="${y - mk * 1.4}" font-size="${mk * 2.8}" fill="#e6edf3">${n}×</text>`);
    }
    svg.setAttribute('viewBox', `${vb.x} ${vb.y} ${s} ${s}`);
    svg.innerHTML = parts.join('');
  }

  function coefList(a, dropTrailingZeros) {
    if (!Array.isArray(a)) return '—';
    let n = a.length;
    if (dropTrailingZeros) while (n > 1 && a[n - 1] === 0) n--;
    const shown = a.slice(0, n).map((v) => sig(v, 6)).join(', ');
    return '[' + shown + (n < a.length ? `, 0 ×${a.length - n}` : '') + ']';
  }

  function renderDesign(st) {
    const d = st.design;
    const g = $('guard');
    if (!d) {
      setPill(g, `no adaptive design (${st.mode})`, 'pill-idle');
      $('guard-reason').hidden = true;
      zplaneSvg($('zplane-full'), { x: -1.25, y: -1.25, w: 2.5 }, [], [], true);
      zplaneSvg($('zplane-zoom'), { x: 0.95, y: -0.05, w: 0.1 }, [], [], true);
      for (const k of ['r', 's', 't']) $('coef-' + k).textContent = '—';
      $('coef-theta').textContent = '—';
      return;
    }
    if (d.guard_ok) setPill(g, st.mode === 'paper' ? 'estimate plausible' : 'guard ok', 'pill-ok');
    else setPill(g, st.mode === 'paper' ? 'implausible, not guarded' : 'design held', st.mode === 'paper' ? 'pill-bad' : 'pill-warn');
    const gr = $('guard-reason');
    gr.hidden = !!d.guard_ok || !d.guard_reason;
    gr.textContent = d.guard_ok ? '' : (st.mode === 'paper' ? 'implausible estimate (used anyway): ' : 'last good design kept: ') + (d.guard_reason || '');
    const poles = (d.poles || []).filter((p) => Array.isArray(p) && Number.isFinite(p[0]) && Number.isFinite(p[1]));
    const desired = (d.desired_poles || []).filter((p) => Array.isArray(p) && Number.isFinite(p[0]) && Number.isFinite(p[1]));
    const far = poles.reduce((m, p) => Math.max(m, Math.hypot(p[0], p[1])), 1);
    const R = Math.max(1.25, far * 1.08);
    zplaneSvg($('zplane-full'), { x: -R, y: -R, w: 2 * R }, poles, desired, false);
    // zoom around the desired poles (at 5 kHz they sit just inside z = 1)
    if (desired.length) {
      const cx = desired.reduce((s, p) => s + p[0], 0) / desired.length;
      let hw = Math.abs(1 - cx);
      for (const p of desired) hw = Math.max(hw, Math.abs(p[0] - cx), Math.abs(p[1]));
      for (const p of poles) {
        const dist = Math.hypot(p[0] - cx, p[1]);
        if (dist < Math.max(0.05, 4 * hw)) hw = Math.max(hw, Math.abs(p[0] - cx), Math.abs(p[1]));
      }
      hw = Math.max(hw * 1.35, 1e-4);
      zplaneSvg($('zplane-zoom'), { x: cx - hw, y: -hw, w: 2 * hw }, poles, desired, true);
      $('zoom-caption').textContent = `near z = 1 (±${sig(hw, 2)})`;
      $('zplane-zoom').setAttribute('aria-label', 'desired poles ' + desired.map((p) => `${sig(p[0], 6)} ${p[1] < 0 ? '−' : '+'} ${sig(Math.abs(p[1]), 3)}j`).join(', '));
    }
    $('coef-r').textContent = coefList(d.r, false);
    $('coef-s').textContent = coefList(d.s, true);
    $('coef-t').textContent = coefList(d.t, true);
    const act = st.estimators && st.estimators[st.active];
    $('coef-theta').textContent = act ? `E${st.active} ` + coefList(act.theta, false) : '—';
  }

  /* ───────────────────────────── controls ───────────────────────────── */

  const FIELD_LABEL = { reference_n: 'F_ref', wn_rad_s: 'ωn', xi: 'ξ', lam: 'λ', reset_steps: 'reset period' };
  const FIELD_UNIT = { reference_n: 'N', wn_rad_s: 'rad/s', xi: '', lam: '', reset_steps: 'steps' };

  function bindings(st) {
    const t = st.tuning || {};
    return [
      [$('in-reference'), st.reference_n ?? t.reference_n],
      [$('in-wn'), t.wn_rad_s],
      [$('in-xi'), t.xi],
      [$('in-lam'), t.lam],
      [$('in-reset'), t.reset_steps],
    ];
  }

  function editing(el) { return document.activeElement === el || el.classList.contains('dirty'); }

  function syncControls(st) {
    const ranges = st.tuning_ranges || {};
    for (const [el, v] of bindings(st)) {
      const key = el.dataset.range;
      const rg = ranges[key];
      const hint = $(el.getAttribute('aria-describedby').split(' ')[0]);
      if (Array.isArray(rg) && rg.length === 2) {
        el.min = rg[0]; el.max = rg[1];
        const inline = hint.classList.contains('rg');
        const txt = inline ? `${sig(rg[0], 4)} … ${sig(rg[1], 4)}` : `range ${sig(rg[0], 6)} … ${sig(rg[1], 6)} ${FIELD_UNIT[key] || ''}`.trim();
        if (hint.textContent !== txt) { hint.textContent = txt; hint.title = `allowed ${sig(rg[0], 8)} … ${sig(rg[1], 8)} ${FIELD_UNIT[key] || ''}`; }
      }
      if (key === 'reset_steps' && Number.isFinite(v)) {
        $('reset-ms').textContent = `covariance reset every ${fmt(v * TS * 1000, 1)} ms per estimator, staggered by half`;
      }
      if (!editing(el) && v !== undefined) el.value = plain(v);
    }
    const mode = $('in-mode');
    if (!editing(mode) && st.mode) mode.value = st.mode;
    const sc = $('in-scenario');
    if (!editing(sc) && st.scenario) {
      if (![...sc.options].some((o) => o.value === st.scenario)) {
        const o = document.createElement('option');
        o.value = st.scenario; o.textContent = st.scenario + ' (inline)';
        sc.appendChild(o);
      }
      sc.value = st.scenario;
      showScenarioDesc();
    }
    const h = st.health || {};
    const sp = $('in-speed'), spMax = $('in-speed-max');
    if (!editing(sp) && !editing(spMax)) {
      spMax.checked = h.speed === null;
      sp.disabled = h.speed === null;
      if (Number.isFinite(h.speed)) sp.value = plain(h.speed);
    }
  }

  function markDirty(ev) {
    const el = ev.target;
    if (el.matches('input, select')) { el.classList.add('dirty'); el.classList.remove('invalid'); }
  }

  function clearDirty(form) {
    for (const el of form.querySelectorAll('.dirty')) el.classList.remove('dirty');
  }

  function showResult(out, err, okText) {
    clearTimeout(out._timer);
    if (err) {
      out.classList.remove('ok');
      out.textContent = err instanceof ServerError ? `Server refused (${err.status}): ${err.message}` : String(err.message || err);
      if (err instanceof ServerError && err.status === 401) out.textContent += ' — open the dashboard once as /?token=… to log in';
    } else {
      out.classList.add('ok');
      out.textContent = okText || 'applied';
      out._timer = setTimeout(() => { out.textContent = ''; out.classList.remove('ok'); }, 8000);
    }
  }

  function readNumber(el, key, rangeOverride) {
    const raw = el.value.trim();
    const name = FIELD_LABEL[key] || el.name || key;
    const unit = FIELD_UNIT[key] !== undefined ? FIELD_UNIT[key] : '';
    if (!mf.validateClient) return raw === '' ? NaN : Number(raw);
    const v = Number(raw);
    if (raw === '' || !Number.isFinite(v)) throw new Error(`${name}: enter a number`);
    if (el.dataset.integer && !Number.isInteger(v)) throw new Error(`${name}: must be a whole number`);
    const rg = rangeOverride || (mf.state && mf.state.tuning_ranges && mf.state.tuning_ranges[key]);
    if (Array.isArray(rg) && (v < rg[0] || v > rg[1])) {
      throw new Error(`${name} = ${raw} is outside ${sig(rg[0], 6)} … ${sig(rg[1], 6)} ${unit}`.trim());
    }
    return v;
  }

  function flagInvalid(el, on) { el.classList.toggle('invalid', !!on); el.setAttribute('aria-invalid', on ? 'true' : 'false'); }

  async function submitWith(form, out, build, send, okText) {
    let body;
    try {
      body = build();
    } catch (e) {
      showResult(out, e);
      return;
    }
    if (body === null) return;
    const btns = form.querySelectorAll('button');
    btns.forEach((b) => { b.dataset.busy = '1'; });
    try {
      const sent = performance.now();
      const st = await send(body);
      mf.lastApplied = { sent, at: performance.now(), form: form.id, body };
      clearDirty(form);
      form.querySelectorAll('input').forEach((el) => flagInvalid(el, false));
      if (st && typeof st === 'object' && 'seq' in st) ingest(st, null);
      showResult(out, null, okText);
    } catch (e) {
      showResult(out, e);
      // point at the field the server named
      if (e instanceof ServerError) {
        for (const el of form.querySelectorAll('input[name]')) {
          if (e.message.includes(el.name) || e.message.includes(el.dataset.range || '\u0000')) flagInvalid(el, true);
        }
      }
    } finally {
      btns.forEach((b) => { delete b.dataset.busy; });
    }
  }

  function wireForms() {
    document.querySelector('.controls').addEventListener('input', markDirty);
    document.querySelector('.controls').addEventListener('keydown', (ev) => {
      if (ev.key === 'Escape' && ev.target.matches('input, select')) {   // drop the edit, show the server value
        ev.target.classList.remove('dirty', 'invalid');
        ev.target.blur();
        if (mf.state) syncControls(mf.state);
      }
    });

    $('f-setpoint').addEventListener('submit', (ev) => {
      ev.preventDefault();
      const el = $('in-reference');
      submitWith(ev.target, $('err-setpoint'), () => {
        try { return { force_n: readNumber(el, 'reference_n') }; } catch (e) { flagInvalid(el, true); throw e; }
      }, (b) => api('PUT', '/api/setpoint', b), 'set-point applied');
    });

    $('f-tuning').addEventListener('submit', (ev) => {
      ev.preventDefault();
      submitWith(ev.target, $('err-tuning'), () => {
        const body = {};
        const t = (mf.state && mf.state.tuning) || {};
        const errs = [];
        for (const el of ev.target.querySelectorAll('input[name]')) {
          const key = el.name;
          let v;
          try { v = readNumber(el, key); flagInvalid(el, false); } catch (e) { flagInvalid(el, true); errs.push(e.message); continue; }
          if (el.classList.contains('dirty') || v !== t[key]) body[key] = v;
        }
        if (errs.length) throw new Error(errs.join('\n'));
        if (!Object.keys(body).length) for (const el of ev.target.querySelectorAll('input[name]')) body[el.name] = Number(el.value);
        return body;
      }, (b) => api('PATCH', '/api/tuning', b), 'tuning applied');
    });

    $('f-mode').addEventListener('submit', (ev) => {
      ev.preventDefault();
      submitWith(ev.target, $('err-mode'), () => ({ mode: $('in-mode').value }),
        (b) => api('PUT', '/api/controller', b), 'mode applied');
    });

    $('f-scenario').addEventListener('submit', (ev) => {
      ev.preventDefault();
      submitWith(ev.target, $('err-scenario'), () => ({ name: $('in-scenario').value }),
        async (b) => { const st = await api('PUT', '/api/scenario', b); clearHistory(); return st; }, 'scenario loaded');
    });
    $('in-scenario').addEventListener('change', showScenarioDesc);

    const run = (action, extra) => submitWith($('f-run'), $('err-run'), () => Object.assign({ action }, extra || {}),
      async (b) => { const st = await api('POST', '/api/run', b); if (action === 'reset') clearHistory(); return st; }, action);
    for (const id of ['btn-start', 'btn-pause', 'btn-reset']) {
      $(id).addEventListener('click', (ev) => run(ev.currentTarget.dataset.action));
    }
    $('f-run').addEventListener('submit', (ev) => {
      ev.preventDefault();
      let steps;
      try { steps = readNumber($('in-steps'), 'steps', [1, 50000]); } catch (e) { showResult($('err-run'), e); return; }
      if (mf.validateClient && !Number.isInteger(steps)) { showResult($('err-run'), new Error('steps: must be a whole number')); return; }
      run('step', { steps });
    });

    $('in-speed-max').addEventListener('change', () => { $('in-speed').disabled = $('in-speed-max').checked; });
    $('f-speed').addEventListener('submit', (ev) => {
      ev.preventDefault();
      submitWith(ev.target, $('err-speed'), () => {
        if ($('in-speed-max').checked) return { factor: null };
        return { factor: readNumber($('in-speed'), 'speed', [0.1, 10]) };
      }, (b) => api('PUT', '/api/run/speed', b), 'speed applied');
    });

    $('f-export').addEventListener('submit', async (ev) => {
      ev.preventDefault();
      const out = $('err-export');
      let s;
      try { s = readNumber($('in-export'), 'export', [0.1, 60]); } catch (e) { showResult(out, e); return; }
      try {
        const r = await fetch('/api/export.csv?seconds=' + encodeURIComponent(s));
        if (!r.ok) {
          const text = await r.text();
          let body = text; try { body = JSON.parse(text); } catch (e) { /* plain text */ }
          throw new ServerError(r.status, errorText(r.status, body));
        }
        const blob = await r.blob();
        const a = document.createElement('a');
        a.href = URL.createObjectURL(blob);
        const scen = (mf.state && mf.state.scenario) || 'run';
        a.download = `millforce-${scen}-last-${s}s.csv`;
        document.body.appendChild(a);
        a.click();
        a.remove();
        setTimeout(() => URL.revokeObjectURL(a.href), 5000);
        showResult(out, null, `downloaded ${(blob.size / 1024).toFixed(0)} kB`);
      } catch (e) { showResult(out, e); }
    });

    $('in-window').addEventListener('change', () => { mf.windowS = Number($('in-window').value); redraw(); });
    $('btn-freeze').addEventListener('click', () => {
      mf.frozen = !mf.frozen;
      const b = $('btn-freeze');
      b.setAttribute('aria-pressed', String(mf.frozen));
      b.textContent = mf.frozen ? 'Resume charts' : 'Pause charts';
      $('freeze-hint').textContent = mf.frozen
        ? 'paused · drag to zoom, double-click to unzoom; data keeps recording'
        : 'live · pause to inspect (drag to zoom)';
      redraw();
    });
  }

  function showScenarioDesc() {
    const name = $('in-scenario').value;
    const s = mf.scenarios.find((x) => x.name === name);
    $('scenario-desc').textContent = s ? s.description || '' : '';
  }

  /* ───────────────────────────── events ───────────────────────────── */

  function resetEstimator(ev) {
    const m = /estimator\s*#?\s*(\d)|\bE(\d)\b|\[(\d)\]/i.exec(ev.detail || '');
    if (m) return Number(m[1] ?? m[2] ?? m[3]);
    // otherwise: the estimator whose last reset step matches this time
    const st = mf.state;
    if (st && st.estimators) {
      const k = Math.round(ev.t_s / TS);
      const rs = (st.tuning && st.tuning.reset_steps) || 500;
      for (let e = 0; e < 2; e++) {
        const est = st.estimators[e];
        if (est && Number.isFinite(est.last_reset_step) && ((k - est.last_reset_step) % rs + rs) % rs === 0) return e;
      }
    }
    return -1;
  }

  let eventsBusy = false;
  async function pollEvents() {
    if (eventsBusy) return;
    eventsBusy = true;
    try {
      let changed = false;
      {
        // a busy loop logs a lot: start from (and skip ahead to) the newest EVENT_PAGE events
        if (mf.newestEventId === undefined) {
          const head = await api('GET', '/api/events?since=0&limit=1');
          mf.newestEventId = head && Number.isFinite(head.newest_id) ? head.newest_id : 0;
          mf.lastEventId = Math.max(mf.lastEventId, mf.newestEventId - EVENT_PAGE);
        } else if (Number.isFinite(mf.newestEventId) && mf.newestEventId - mf.lastEventId > EVENT_PAGE) {
          mf.lastEventId = mf.newestEventId - EVENT_PAGE;
        }
        const r = await api('GET', `/api/events?since=${Math.max(0, mf.lastEventId)}&limit=${EVENT_PAGE}`);
        if (r && Number.isFinite(r.newest_id)) mf.newestEventId = r.newest_id;
        const evs = (r && r.events) || [];
        for (const ev of evs) {
          if (ev.id <= mf.lastEventId) continue;
          mf.lastEventId = ev.id;
          mf.events.push(ev);
          changed = true;
          const sameRun = ev.run_id === undefined || !mf.state || mf.state.run_id === undefined || ev.run_id === mf.state.run_id;
          if (ev.kind === 'cov_reset' && Number.isFinite(ev.t_s) && sameRun) mf.resets.push({ t: ev.t_s, est: resetEstimator(ev) });
        }
      }
      if (mf.events.length > MAX_EVENTS) mf.events.splice(0, mf.events.length - MAX_EVENTS);
      if (changed) renderEvents();
    } catch (e) {
      /* the link indicator shows connectivity; try again next period */
    } finally {
      eventsBusy = false;
    }
  }

  // event families: filter chips; bursts of the same family within COALESCE_S collapse into one row
  const FAMILIES = [
    ['resets', 'covariance resets', ['cov_reset'], false],
    ['switches', 'estimator switches', ['estimator_switch'], false],
    ['guard', 'guard', ['guard_trip', 'guard_clear'], true],
    ['saturation', 'saturation', ['saturation_on', 'saturation_off'], true],
    ['alarms', 'alarms & faults', ['alarm', 'fault'], true],
    ['commands', 'commands & scenario', ['command', 'scenario'], true],
    ['other', 'other', [], true],
  ];
  const COALESCE = new Set(['resets', 'switches', 'guard', 'saturation']);
  const COALESCE_S = 0.5;     // gap that ends a burst
  const BURST_S = 2.0;        // longest burst one row stands for
  const familyOf = (kind) => {
    const f = FAMILIES.find((x) => x[2].includes(kind));
    if (f) return f[0];
    return /alarm|fault/.test(kind) ? 'alarms' : 'other';
  };

  function buildEventFilters() {
    const box = $('event-filters');
    box.innerHTML = FAMILIES.map(([key, label, , on]) =>
      `<label><input type="checkbox" id="ev-f-${key}" data-family="${key}"${on ? ' checked' : ''}> ${esc(label)} ` +
      `<span class="cnt" id="ev-c-${key}">0</span></label>`).join('');
    box.addEventListener('change', renderEvents);
  }

  function renderEvents() {
    const on = {};
    const counts = {};
    for (const [key] of FAMILIES) { on[key] = $('ev-f-' + key).checked; counts[key] = 0; }
    const rows = [];
    for (let i = mf.events.length - 1; i >= 0; i--) {
      const ev = mf.events[i];
      const fam = familyOf(ev.kind);
      counts[fam]++;
      if (!on[fam] || rows.length >= MAX_EVENT_ROWS) continue;
      const last = rows[rows.length - 1];
      if (last && COALESCE.has(fam) && last.fam === fam && last.t0 - ev.t_s <= COALESCE_S && last.t1 - ev.t_s <= BURST_S) {
        last.n++; last.t0 = ev.t_s; last.kinds.add(ev.kind);
        continue;
      }
      rows.push({ fam, ev, n: 1, t0: ev.t_s, t1: ev.t_s, kinds: new Set([ev.kind]) });
    }
    $('event-list').innerHTML = rows.map(({ ev, n, t0, t1, kinds }) => {
      const kind = [...kinds].map((k) => k.replace(/_/g, ' ')).join(' / ');
      const detail = n > 1 ? `<span class="ev-n">×${n} in ${fmt(t0, 3)} – ${fmt(t1, 3)} s · latest:</span> ${esc(ev.detail || '')}`
        : esc(ev.detail || '');
      return `<li class="ev-${esc(ev.kind)}" data-id="${ev.id}"><span class="ev-t">${fmt(ev.t_s, 3)} s</span>` +
        `<span class="ev-kind">${esc(kind)}</span><span class="ev-detail">${detail}</span></li>`;
    }).join('');
    for (const [key] of FAMILIES) $('ev-c-' + key).textContent = String(counts[key]);
  }

  /* ───────────────────────────── telemetry link ───────────────────────────── */

  function setConn(c) {
    mf.conn = c;
    const labels = { live: ['live · websocket', 'pill-ok'], polling: ['polling · socket lost', 'pill-warn'],
      offline: ['offline', 'pill-bad'], connecting: ['connecting', 'pill-idle'] };
    const [t, cls] = labels[c] || [c, 'pill-idle'];
    setPill($('st-conn'), t, cls);
  }

  let ws = null, wsBackoff = 500, pollTimer = null, pollBusy = false, reconnectTimer = null;

  function connect() {
    clearTimeout(reconnectTimer);
    const url = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/ws/telemetry';
    try { ws = new WebSocket(url); } catch (e) { scheduleReconnect(); return; }
    ws.onopen = () => { wsBackoff = 500; stopPolling(); setConn('live'); };
    ws.onmessage = (m) => {
      let f;
      try { f = JSON.parse(m.data); } catch (e) { return; }
      if (f && f.type === 'frame' && f.state) { mf.frames++; ingest(f.state, f.samples); }
    };
    ws.onclose = () => { ws = null; startPolling(); scheduleReconnect(); };
    ws.onerror = () => { /* onclose follows */ };
  }

  function scheduleReconnect() {
    clearTimeout(reconnectTimer);
    reconnectTimer = setTimeout(connect, wsBackoff);
    wsBackoff = Math.min(5000, wsBackoff * 2);
  }

  function startPolling() {
    if (pollTimer) return;
    setConn('polling');
    pollTimer = setInterval(pollOnce, POLL_MS);
  }
  function stopPolling() { clearInterval(pollTimer); pollTimer = null; }

  async function pollOnce() {
    if (pollBusy) return;
    pollBusy = true;
    try {
      const st = await api('GET', '/api/state');
      let since = mf.buffers.lastSeq;
      if (!Number.isFinite(since) || since > st.seq) since = Math.max(0, st.seq - Math.round(mf.windowS / TS));
      const every = Math.max(1, Math.round((st.seq - since) / 3000));
      const tel = await api('GET', `/api/telemetry?since=${since}&every=${every}&limit=5000`);
      mf.polls++;
      ingest(st, tel, true);
      if (mf.conn === 'offline') setConn('polling');
    } catch (e) {
      setConn('offline');
    } finally {
      pollBusy = false;
    }
  }

  /* ───────────────────────────── scene ───────────────────────────── */

  async function loadScene() {
    const box = $('scene-box');
    const ph = $('scene-placeholder');
    // ?scene=off: no embedded 3D view (software WebGL at 30 Hz costs a weak machine more than a core)
    if (new URLSearchParams(location.search).get('scene') === 'off') {
      mf.scene = { error: 'switched off' };
      ph.textContent = '3D scene switched off (?scene=off in the address).';
      ph.hidden = false;
      return;
    }
    try {
      // ask the OpenAPI schema first so that a server without the endpoint costs no 404 in the console
      const spec = await api('GET', '/openapi.json');
      if (!spec || !spec.paths || !spec.paths['/api/scene']) throw new Error('no /api/scene on this server');
      const sc = await api('GET', '/api/scene');
      if (!sc || !sc.url) throw new Error('the server reports no scene URL');
      mf.scene = sc;
      const fr = document.createElement('iframe');
      fr.id = 'scene-frame';
      fr.title = '3D scene (viser): machine, slide and tool';
      fr.src = sc.url;
      fr.setAttribute('allow', 'fullscreen');
      box.appendChild(fr);
      ph.hidden = true;
      const open = $('scene-open');
      open.href = sc.url;
      open.hidden = false;
    } catch (e) {
      mf.scene = { error: String(e.message || e) };
      ph.textContent = '3D scene not available on this server (' + (e.message || e) + ').';
      ph.hidden = false;
    }
  }

  /* ───────────────────────────── start ───────────────────────────── */

  async function loadScenarios() {
    try {
      const r = await api('GET', '/api/scenarios');
      mf.scenarios = (r && r.scenarios) || [];
      const sel = $('in-scenario');
      sel.innerHTML = mf.scenarios.map((s) => `<option value="${esc(s.name)}">${esc(s.name)}</option>`).join('');
      if (mf.state && mf.state.scenario) sel.value = mf.state.scenario;
      showScenarioDesc();
    } catch (e) {
      showResult($('err-scenario'), e);
    }
  }

  async function backfill() {
    const st = await api('GET', '/api/state');
    const since = Math.max(0, st.seq - Math.round(mf.windowS / TS));
    const every = Math.max(1, Math.round((st.seq - since) / 4000));
    const tel = await api('GET', `/api/telemetry?since=${since}&every=${every}&limit=5000`);
    ingest(st, tel, true);
  }

  async function main() {
    makeCharts();
    buildEventFilters();
    wireForms();
    setConn('connecting');
    await Promise.all([loadScenarios(), loadScene(), backfill().catch(() => setConn('offline'))]);
    if (mf.state) syncControls(mf.state);
    connect();
    // redraw from requestAnimationFrame: a slow compositor (software GL) gets fewer draws instead of a backlog
    let lastDraw = 0;
    const tick = (now) => {
      if (now - lastDraw >= REDRAW_MS) { lastDraw = now; redraw(); }
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
    // …but never let the charts stall: when frames are starved (hidden tab, software compositor on a busy
    // machine) redraw at least every STARVED_MS from a timer
    setInterval(() => {
      const now = performance.now();
      if (now - lastDraw >= STARVED_MS) { lastDraw = now; redraw(); }
    }, STARVED_MS / 2);
    setInterval(pollEvents, EVENTS_MS);
    pollEvents();
    window.addEventListener('resize', sizeCharts);
  }

  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', main);
  else main();
})();
