/* The adaptive loop's own controls and readouts: the known-plant structure and integral action switches,
 * the teach-in (start a cut, store the learned model beside the recorded runs), and the estimate's
 * quality — the model's gain at ωn against the linearised plant's, and the guard's rejections a second. */

import { api } from './api.js';
import { showResult } from './controls.js';
import { $ } from './dom.js';
import { fmt, sig } from './format.js';
import { ingest } from './history.js';

async function send(out, method, path, body, ok) {
  try {
    const st = await api(method, path, body);
    if (st && typeof st === 'object' && 'seq' in st) ingest(st, null);
    showResult(out, null, typeof ok === 'function' ? ok(st) : ok);
  } catch (e) {
    showResult(out, e);
  }
}

/** The switches, the teach-in state and the estimate quality from a state snapshot. */
export function renderAdaptive(st) {
  const t = st.tuning || {};
  for (const [id, key] of [['in-integral', 'integral'], ['in-known-plant', 'known_plant']]) {
    const el = $(id);
    if (document.activeElement !== el && typeof t[key] === 'boolean') el.checked = t[key];
  }
  const e = st.estimate || {};
  $('est-model').textContent = Number.isFinite(e.model_gain_wn_n_per_um) ? sig(e.model_gain_wn_n_per_um, 3) : '—';
  $('est-true').textContent = Number.isFinite(e.true_gain_wn_n_per_um) ? sig(e.true_gain_wn_n_per_um, 3) : '—';
  $('est-ratio').textContent = Number.isFinite(e.ratio) ? fmt(e.ratio, 2) + '×' : '—';
  $('est-rej').textContent = Number.isFinite(e.rejections_per_s) ? fmt(e.rejections_per_s, 1) : '—';
  const tc = st.teach || {};
  const sm = tc.start_model;
  let txt = tc.teaching ? 'teach-in cut running (slide held)…' :
    (Number.isFinite(tc.taught_reference_n) ? `taught F_ref ${fmt(tc.taught_reference_n, 2)} N` : 'no teach-in yet');
  txt += sm ? ` · estimator started from the taught gain ${sig(sm.gain_n_per_um, 3)} N/µm (${sm.tool} / ${sm.material})`
    : ' · estimator started from θ0';
  $('teach-state').textContent = txt;
  $('btn-teach').disabled = !!tc.teaching;
}

/** Wire the switches and the teach-in buttons (once, at start). */
export function wireAdaptive() {
  const out = $('err-adaptive');
  for (const [id, key] of [['in-integral', 'integral'], ['in-known-plant', 'known_plant']]) {
    $(id).addEventListener('change', (ev) => send(out, 'PATCH', '/api/tuning', { [key]: ev.target.checked },
      `${key} = ${ev.target.checked}`));
  }
  $('f-teach').addEventListener('submit', (ev) => {
    ev.preventDefault();
    const factor = Number($('in-teach-factor').value);
    const revolutions = Number($('in-teach-revs').value);
    send(out, 'POST', '/api/teach-in', { factor, revolutions }, 'teach-in started');
  });
  $('btn-store-model').addEventListener('click', () => send(out, 'POST', '/api/teach-in/model', undefined,
    (r) => `model stored: ${sig(r.model.gain_n_per_um, 3)} N/µm for ${r.model.tool} / ${r.model.material}`));
}
