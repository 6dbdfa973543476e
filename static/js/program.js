/* The NC program beside the surface chart (docs/nc-programs.md, docs/api.md): the blocks the loop cuts —
 * number, x range, planned feed and radial position, the deviation so far and the status (pending,
 * cutting, in tolerance, out of tolerance, repeated), from the block records the hybrid panel polls
 * (GET /api/nc/blocks) —, a G-code program loaded from a file (PUT /api/nc/program: a new run from t = 0)
 * and the program the loop cuts exported as G-code (GET /api/nc/program.nc). */

import { api, refusal } from './api.js';
import { authHeaders } from './auth.js';
import { $ } from './dom.js';
import { showResult } from './controls.js';
import { onBlocks } from './hybrid.js';
import { mf, onState } from './state.js';

const MAX_PROGRAM_BYTES = 64 * 1024;   // the service's body limit for PUT /api/nc/program (docs/api.md)
const STATUS_TEXT = { pending: 'pending', cutting: 'cutting', in_tolerance: 'in tolerance',
  out_of_tolerance: 'out of tolerance', repeated: 'repeated, in tolerance' };

// name: the file the page loaded (the server keeps the program, not its file name), loadedRun: the run the
// load started, numbers: its blocks' numbers (a reset cuts them again under the same name, another
// program or scenario does not); runId: the run of the page's state
const pg = mf.program = { name: null, runId: null, loadedRun: null, numbers: null, rows: [], records: null };

/** The name of what the table lists: the file loaded here while its blocks are cut, else what it is. */
function programName(r) {
  const blocks = r ? r.blocks : [];
  const key = blocks.map((b) => b.number).join(',');
  if (pg.name && pg.numbers === null && r && pg.runId !== null && pg.runId >= pg.loadedRun) pg.numbers = key;
  const gcode = blocks.some((b) => b.line !== null);
  if (gcode && pg.name && (pg.numbers === null ? pg.runId === null || pg.runId < pg.loadedRun : pg.numbers === key)) {
    return pg.name;
  }
  const scen = (mf.state && mf.state.scenario) || 'the scenario';
  return gcode ? 'a G-code program' : `${scen}'s blocks`;
}

/** What a block's status cell says: its status, how often a repeat re-cut it, a repeat still to come. */
export function statusText(b, r) {
  const queue = r && r.repeating ? r.repeat_blocks : [];
  if (queue[0] === b.number) {   // the block the running repeat pass is on
    return b.status === 'pending' ? 'repeat: approaching' : `${STATUS_TEXT[b.status] || b.status} (repeat)`;
  }
  let t = STATUS_TEXT[b.status] || b.status;
  if (b.status === 'repeated' ? b.repeats > 1 : b.repeats > 0) t += ` (repeated ×${b.repeats})`;
  if (queue.includes(b.number)) t += ' · repeat queued';
  return t;
}

/** The deviation cell: the larger of the stock left (−) and the overcut (+), µm, produced − planned. */
function deviation(b) {
  if (!b.cut) return ['—', ''];
  const v = b.max_overcut_um > b.max_stock_um ? b.max_overcut_um : -b.max_stock_um;
  const title = `stock left ${b.max_stock_um.toFixed(1)} µm, overcut ${b.max_overcut_um.toFixed(1)} µm`;
  const shown = Math.abs(v).toFixed(1);
  return [(shown === '0.0' ? '' : v > 0 ? '+' : '−') + shown, title];
}

function cells(b, r) {
  const [dev, devTitle] = deviation(b);
  return [
    { text: 'N' + b.number, title: b.line ? `line ${b.line} of the program` : 'a block of the scenario' },
    { text: `${b.x_from_mm.toFixed(3)} – ${b.x_to_mm.toFixed(3)}` },
    { text: b.feed_mm_min.toFixed(0) },
    { text: b.planned_um.toFixed(1) },
    { text: dev, title: devTitle },
    { text: statusText(b, r), title: b.reason || '', cls: 'st-' + b.status },
  ];
}

function summary(r) {
  const n = r.blocks.length;
  const count = (s) => r.blocks.filter((b) => b.status === s).length;
  const parts = [`${n} block${n === 1 ? '' : 's'}`];
  const done = count('in_tolerance') + count('repeated');
  if (done) parts.push(`${done} in tolerance`);
  if (count('out_of_tolerance')) parts.push(`${count('out_of_tolerance')} out of tolerance`);
  if (count('cutting')) parts.push('1 cutting');
  if (count('pending')) parts.push(`${count('pending')} pending`);
  return parts.join(' · ') + ` (±${r.tolerance_um} µm)`;
}

function render(r) {
  pg.records = r;
  const body = $('nc-table').tBodies[0];
  const blocks = r ? r.blocks : [];
  while (pg.rows.length > blocks.length) pg.rows.pop().remove();
  while (pg.rows.length < blocks.length) {
    const tr = body.insertRow();
    for (let i = 0; i < 6; i++) tr.insertCell();
    pg.rows.push(tr);
  }
  blocks.forEach((b, i) => {
    const tr = pg.rows[i];
    tr.dataset.number = b.number;
    tr.dataset.status = b.status;
    tr.className = b.status === 'cutting' ? 'nc-now' : '';
    cells(b, r).forEach((c, j) => {
      const td = tr.cells[j];
      if (td.textContent !== c.text) td.textContent = c.text;
      if ((td.title || '') !== (c.title || '')) td.title = c.title || '';
      if ((td.className || '') !== (c.cls || '')) td.className = c.cls || '';
    });
  });
  $('nc-empty').hidden = blocks.length > 0;
  $('nc-program-sum').textContent = r ? summary(r) : '';
  const name = programName(r);
  pg.shown = name;
  if ($('nc-program-name').textContent !== name) $('nc-program-name').textContent = name;
}

async function loadProgram(file) {
  const out = $('err-program');
  if (file.size > MAX_PROGRAM_BYTES) {
    showResult(out, new Error(`${file.name}: ${file.size} bytes, more than the ${MAX_PROGRAM_BYTES} the ` +
      'server takes in one request; load a shorter program'));
    return;
  }
  try {
    const st = await api('PUT', '/api/nc/program', { program: await file.text() });
    pg.name = file.name;
    pg.loadedRun = st.run_id;
    pg.numbers = null;
    showResult(out, null, `loaded ${file.name}: a new run from t = 0`);
    render(pg.records);   // the name, if the new run's records are here already; the new run polls them
  } catch (e) { showResult(out, e); }
}

/** The program the loop cuts, downloaded as G-code. */
async function exportProgram() {
  const out = $('err-program');
  try {
    const r = await fetch('/api/nc/program.nc', { headers: authHeaders() });
    if (!r.ok) throw refusal(r.status, await r.text());
    const blob = await r.blob();
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    const base = pg.shown === pg.name && pg.name ? pg.name.replace(/\.[^.]*$/, '')
      : (mf.state && mf.state.scenario) || 'program';
    a.download = `${base}.nc`;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 5000);
    showResult(out, null, `exported ${a.download} (${blob.size} bytes)`);
  } catch (e) { showResult(out, e); }
}

/** The program's table, its file picker and its export (once, after the hybrid panel). */
export function makeProgram() {
  const input = $('in-program');
  $('btn-load-program').addEventListener('click', () => input.click());
  input.addEventListener('change', () => {
    const file = input.files && input.files[0];
    input.value = '';   // the same file again is a new load
    if (file) loadProgram(file);
  });
  $('btn-export-program').addEventListener('click', exportProgram);
  onBlocks(render);
  onState((st) => { pg.runId = st.run_id; });
  render(null);
}
