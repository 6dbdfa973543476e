/* The HTTP client of the server's REST API (docs/api.md): JSON in and out, and a refusal turned into
 * a ServerError whose message is the server's own words (field, message, allowed range). */

export class ServerError extends Error {
  constructor(status, text) { super(text); this.status = status; }
}

/** The readable text of an error body. FastAPI/pydantic: {"detail": [{"loc": [...], "msg": "..."}]};
 * ours: {"detail": [{"field", "message", "allowed"}]}, {"detail": "..."} or {"error": ...}. */
export function errorText(status, body) {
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

/** A ServerError for a response that is not ok (its body already read as text). */
export function refusal(status, text) {
  let body = text;
  try { body = text ? JSON.parse(text) : null; } catch (e) { /* plain text */ }
  return new ServerError(status, errorText(status, body));
}

/** method path [body] → the parsed JSON answer; throws ServerError when the server refuses. */
export async function api(method, path, body) {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const r = await fetch(path, init);
  const text = await r.text();
  if (!r.ok) throw refusal(r.status, text);
  try { return text ? JSON.parse(text) : null; } catch (e) { return text; }
}
