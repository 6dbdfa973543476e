/* Page plumbing shared by the panels: element lookup, the theme's colours (CSS custom properties in
 * style.css) and the coloured status pills. */

export const $ = (id) => document.getElementById(id);

const css = getComputedStyle(document.documentElement);
/** The value of a CSS custom property of the page, e.g. cssVar('--force'). */
export const cssVar = (name) => css.getPropertyValue(name).trim();

/** A status pill: its text and its colour class (pill-ok, pill-warn, pill-bad, pill-info, pill-idle). */
export function setPill(el, text, cls) {
  el.textContent = text;
  el.className = 'pill ' + (cls || 'pill-idle');
}
