/* The embedded 3D scene: the viser page the server names (GET /api/scene) in an iframe, with a link to
 * open it in its own tab; `?scene=off` in the page address leaves it out. */

import { api } from './api.js';
import { $ } from './dom.js';
import { mf } from './state.js';

/** The scene into its box, or the reason there is none into the placeholder (mf.scene: {url} or {error}). */
export async function loadScene() {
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
