/* millforce operator dashboard: the entry module (index.html loads it as <script type="module">).
 *
 * Talks to the server only over HTTP and the telemetry WebSocket (docs/api.md). Charts are uPlot, a
 * global script served by the server from the installed `uplot-python` package at /vendor/uplot/.
 * Everything the page keeps is `window.millforce` (state.js). This module only puts the pieces together
 * in their start order. */

import { ensureLogin } from './auth.js';
import { renderAdaptive, wireAdaptive } from './adaptive.js';
import { startAnalysis } from './bode.js';
import { buildEventFilters, startEvents } from './events.js';
import { loadFaults, wireFaults } from './faults.js';
import { loadScenarios, renderControls, syncControls, wireForms } from './controls.js';
import { backfill, connect, loadChannels } from './link.js';
import { makeCharts, startRedrawing } from './charts.js';
import { makeHybrid } from './hybrid.js';
import { makeLobes } from './lobes.js';
import { makeSpectrum } from './spectrum.js';
import { loadControllers, renderPluginTuning, wirePluginTuning } from './plugins.js';
import { makeProgram } from './program.js';
import { mf, onState } from './state.js';
import { loadScene } from './scene.js';
import { renderDesign } from './design.js';
import { renderStatus, wireBanners } from './status.js';
import { renderWear, startTools } from './tools.js';

onState(renderStatus);
onState(renderControls);
onState(renderDesign);
onState(renderAdaptive);
onState(renderWear);
onState(renderPluginTuning);

async function main() {
  await ensureLogin();  // beyond loopback: the tab's token first (the login form asks for it)
  // the channel list first: the charts' units and the telemetry requests come from it
  try { await loadChannels(); } catch (e) { mf.channels = null; }
  makeCharts();
  makeHybrid();
  makeSpectrum();
  makeLobes();
  makeProgram();
  buildEventFilters();
  wireForms();
  wireBanners();
  wireAdaptive();
  wireFaults();
  wirePluginTuning();
  await Promise.all([loadScenarios(), loadControllers(), loadScene(), backfill()]);
  if (mf.state) syncControls(mf.state);
  connect();
  loadFaults();  // the test section after the live view (it reads the OpenAPI document)
  startRedrawing();
  startEvents();
  startAnalysis();
  startTools();
}

main();
