/* The controllers the server knows (GET /api/controllers): the built-ins and the plugins it loaded at start.
 * The plugins join the controller selects (mode, resume); the running controller's own tunables, as it
 * declares them (name, unit, range, what it does), get a form of their own, which checks the ranges
 * before sending them to the controller's tuning_path and follows st.controller_tuning. */

import { api } from './api.js';
import { $ } from './dom.js';
import { compact, esc, plain, sig } from './format.js';
import { ingest } from './history.js';
import { mf } from './state.js';
import { showResult } from './controls.js';

let shownFor = null;   // the controller whose fields the form holds

const spec = (name) => (mf.controllers || []).find((c) => c.name === name);

/** The listing into mf.controllers; each plugin an option of the controller selects. */
export async function loadControllers() {
  try {
    const r = await api('GET', '/api/controllers');
    mf.controllers = (r && r.controllers) || [];
  } catch (e) {
    mf.controllers = [];
    showResult($('err-mode'), e);
    return;
  }
  for (const id of ['in-mode', 'in-recover-mode']) {
    const sel = $(id);
    for (const c of mf.controllers) {
      if ([...sel.options].some((o) => o.value === c.name)) continue;
      const o = document.createElement('option');
      o.value = c.name;
      o.textContent = `${c.name} (plugin)`;
      o.title = c.label;
      sel.appendChild(o);
    }
  }
  if (mf.state) renderPluginTuning(mf.state);
}

function fieldsFor(c) {
  return c.tunables.map((t, i) => {
    const id = `in-own-${i}`;
    const step = t.kind === 'integer' ? '1' : 'any';
    return `<div class="field">
      <label for="${id}" title="${esc(t.description)}">${esc(t.name)}</label>
      <input id="${id}" name="${esc(t.name)}" type="number" step="${step}" min="${t.min}" max="${t.max}"
             ${t.kind === 'integer' ? 'data-integer="1"' : ''} inputmode="${t.kind === 'integer' ? 'numeric' : 'decimal'}"
             aria-describedby="${id}-rg">
      <span class="unit">${esc(t.unit === '1' ? '–' : t.unit)}</span>
      <span class="rg" id="${id}-rg" title="allowed ${sig(t.min, 8)} … ${sig(t.max, 8)} ${esc(t.unit)}">${compact(t.min)} … ${compact(t.max)}</span>
      <div class="hint">${esc(t.description)}</div>
    </div>`;
  }).join('');
}

function editing(el) { return document.activeElement === el || el.classList.contains('dirty'); }

/** The running controller's own tunables, when it has any: the form built for it and its values kept. */
export function renderPluginTuning(st) {
  const form = $('f-plugin-tuning');
  const c = spec(st.mode);
  const has = !!(c && c.tunables && c.tunables.length);
  if (form.hidden === has) form.hidden = !has;
  if (!has) { shownFor = null; return; }
  if (shownFor !== c.name) {
    shownFor = c.name;
    $('plugin-tuning-legend').textContent = `${c.name}: its own tunables`;
    $('plugin-fields').innerHTML = fieldsFor(c);
    $('plugin-origin').textContent = c.origin;
    $('plugin-origin').title = c.label;
  }
  const values = st.controller_tuning || {};
  for (const el of $('plugin-fields').querySelectorAll('input[name]')) {
    const v = values[el.name];
    if (!editing(el) && v !== undefined) el.value = plain(v);
  }
}

function readOwn(el, t) {
  const raw = el.value.trim();
  const v = Number(raw);
  if (!mf.validateClient) return raw === '' ? NaN : v;
  if (raw === '' || !Number.isFinite(v)) throw new Error(`${t.name}: enter a number`);
  if (t.kind === 'integer' && !Number.isInteger(v)) throw new Error(`${t.name}: must be a whole number`);
  if (v < t.min || v > t.max) throw new Error(`${t.name} = ${raw} is outside ${sig(t.min, 6)} … ${sig(t.max, 6)} ${t.unit}`);
  return v;
}

/** The form's handler (once, at start): the values changed (or all, when none was) to tuning_path. */
export function wirePluginTuning() {
  const form = $('f-plugin-tuning');
  form.addEventListener('input', (ev) => { if (ev.target.matches('input')) ev.target.classList.add('dirty'); });
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    const out = $('err-plugin-tuning');
    const c = spec(shownFor);
    if (!c) return;
    const body = {};
    const errs = [];
    const now = (mf.state && mf.state.controller_tuning) || {};
    for (const el of form.querySelectorAll('input[name]')) {
      const t = c.tunables.find((x) => x.name === el.name);
      try {
        const v = readOwn(el, t);
        el.classList.remove('invalid');
        if (el.classList.contains('dirty') || v !== now[t.name]) body[t.name] = v;
      } catch (e) { el.classList.add('invalid'); errs.push(e.message); }
    }
    if (errs.length) { showResult(out, new Error(errs.join('\n'))); return; }
    try {
      const st = await api('PATCH', c.tuning_path, body);
      for (const el of form.querySelectorAll('.dirty')) el.classList.remove('dirty');
      if (st && typeof st === 'object' && 'seq' in st) ingest(st, null);
      showResult(out, null, `${c.name}: tunables applied`);
    } catch (e) {
      showResult(out, e);
      for (const el of form.querySelectorAll('input[name]')) if (e.message.includes(el.name)) el.classList.add('invalid');
    }
  });
}
