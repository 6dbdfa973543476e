/* The tool's wear (docs/tool-wear.md): the live monitor from each state snapshot (`wear`: its level, the
 * force growth at the first cut's conditions against the warning and alarm percentages, the cut length,
 * the force the first cut learned) and the tool records kept beside the recorded runs (GET /api/tools,
 * every TOOLS_EVERY_MS; a server without a runs directory has none). */

import { api } from './api.js';
import { $, setPill } from './dom.js';
import { esc, fmt, signed } from './format.js';

const TOOLS_EVERY_MS = 5000;
const PILL = { learning: 'pill-info', ok: 'pill-ok', warning: 'pill-warn', alarm: 'pill-bad' };

/** The live monitor's readouts from a state snapshot. */
export function renderWear(st) {
  const w = st.wear;
  if (!w) return;
  setPill($('wear-level'), w.enabled ? w.level : 'off', w.enabled ? PILL[w.level] : 'pill-idle');
  const meter = $('wear-meter');
  meter.max = w.alarm_pct * 1.5;
  meter.low = w.warning_pct;
  meter.high = w.alarm_pct;
  meter.optimum = 0;
  meter.value = Math.max(0, Number.isFinite(w.growth_pct) ? w.growth_pct : 0);
  $('wear-growth').textContent = Number.isFinite(w.growth_pct) ? `${signed(w.growth_pct, 1)} %` :
    (w.enabled ? `learning ${w.learned_revolutions ?? 0}/${w.learn_revolutions} rev` : '—');
  $('wear-limits').textContent = `warning ${fmt(w.warning_pct, 0)} %, alarm ${fmt(w.alarm_pct, 0)} % (${w.alarm_reaction})`;
  $('wear-tool').textContent = `${w.tool} · ${w.material}` + (w.from_record ? ' (from its record)' : '');
  $('wear-cut').textContent = `${fmt(w.cut_length_mm, 1)} mm (this run ${fmt(w.run_cut_length_mm, 1)} mm)`;
  const r = w.reference;
  $('wear-ref').textContent = r ? `${fmt(r.force_n, 2)} N at a_e ${fmt(r.ae_mm, 3)}, a_p ${fmt(r.ap_mm, 2)}, f_z ${fmt(r.fz_mm, 3)} mm`
    : 'not yet learned';
}

function renderTools(body) {
  const rows = (body.tools || []).map((t) => `<tr><th scope="row">${esc(t.tool)}</th>`
    + `<td class="num">${fmt(t.cut_length_mm, 1)}</td><td class="num">${t.growth_pct === null ? '—' : signed(t.growth_pct, 1)}</td>`
    + `<td class="num">${t.max_growth_pct === null ? '—' : signed(t.max_growth_pct, 1)}</td>`
    + `<td><span class="pill ${PILL[t.level] || 'pill-idle'}">${esc(t.level)}</span></td><td class="num">${t.runs}</td></tr>`);
  $('wear-tools-body').innerHTML = rows.join('') || '<tr><td colspan="6">no tool records yet</td></tr>';
  $('wear-tools-where').textContent = body.path === null ? 'this server keeps no runs directory' : body.path;
}

/** Poll the tool records (once now, then every TOOLS_EVERY_MS). */
export function startTools() {
  const out = $('err-tools');
  const poll = async () => {
    try {
      renderTools(await api('GET', '/api/tools'));
      out.textContent = '';
    } catch (e) {
      $('wear-tools-body').innerHTML = '<tr><td colspan="6">—</td></tr>';
      out.textContent = e.status === 404 ? 'this server keeps no runs directory: no tool records' : String(e.message || e);
    }
  };
  poll();
  setInterval(poll, TOOLS_EVERY_MS);
}
