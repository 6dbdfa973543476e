/* The access token of this tab. Beyond loopback the server wants a token for every read of data
 * (the viewer's: reads only; the operator's: reads and writes). The page asks for it once, keeps it in
 * sessionStorage (this tab only, gone with it), and sends it as a bearer header on fetch and as
 * ?token= on the WebSocket and the scene's page (whose ?token= also sets the cookie that authorises
 * the scene's own WebSocket). On loopback without tokens nothing is asked. */

import { $ } from './dom.js';

const KEY = 'millforce_token';

/** The token of this tab ('' when none). */
export function token() {
  try { return sessionStorage.getItem(KEY) || ''; } catch (e) { return ''; }
}

/** Headers that carry the token (empty without one). */
export function authHeaders() {
  const t = token();
  return t ? { Authorization: 'Bearer ' + t } : {};
}

/** `url` with `token=` added to its query (unchanged without a token). */
export function withToken(url) {
  const t = token();
  if (!t) return url;
  return url + (url.includes('?') ? '&' : '?') + 'token=' + encodeURIComponent(t);
}

async function probe() {
  const r = await fetch('/api/state', { headers: authHeaders() });
  return r.status;
}

/** Resolves once the server answers reads: at once when it needs no token or the tab's token works;
 * else the login form (#login) asks for one until the server takes it. */
export async function ensureLogin() {
  if ((await probe()) !== 401) return;
  try { sessionStorage.removeItem(KEY); } catch (e) { /* storage off: the form asks every time */ }
  const form = $('login');
  const input = $('login-token');
  const msg = $('login-msg');
  form.hidden = false;
  input.focus();
  await new Promise((resolve) => {
    form.addEventListener('submit', async (ev) => {
      ev.preventDefault();
      sessionStorage.setItem(KEY, input.value.trim());
      const status = await probe();
      if (status === 401) {
        sessionStorage.removeItem(KEY);
        msg.textContent = 'The server does not know this token.';
        input.select();
        return;
      }
      form.hidden = true;
      input.value = '';
      resolve();
    });
  });
}
