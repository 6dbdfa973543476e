"""Mechanistic milling force with tooth passing (Altintas, straight flutes), integrated in closed form.

Per engaged tooth at immersion angle φ (measured from the feed-normal axis in the cutter's sense of
rotation): chip thickness h = f_z·sin φ, tangential F_t = K_tc·a_p·h + K_te·a_p and radial
F_r = K_rc·a_p·h + K_re·a_p, resolved into the feed force F_f = −F_t cos φ − F_r sin φ and the feed-normal
force F_fn = F_t sin φ − F_r cos φ (N). Up milling engages φ ∈ [0, φ_ex], down milling [π − φ_ex, π],
with φ_ex = arccos(1 − 2 a_e / D).

A 5 kHz sample spans 7.2° of cutter rotation at 6000 rpm while a tooth is engaged for ~16°: point
samples alias badly. The force is therefore averaged over each sample interval with the antiderivatives
G_f, G_fn of F_f, F_fn in φ (exact, not a quadrature).

With a vibrating tool point (:mod:`controller.plant.vibration`) the chip gains the regeneration, h = (f_z +
Δx) sin φ + Δy cos φ with Δq the tool point's displacement now minus one tooth period back, and the same
closed form integrates its cos φ part (:meth:`ForceModel.chip_integral`).

Radial runout r (``runout_um``, phase θ = ``runout_phase_deg``): tooth j, which trails tooth 0 by j
pitches, has the radius R + r_j with r_j = r·cos(θ − j·2π/N). On circular tooth paths a tooth cuts
the surface left by all the teeth before it (Kline & DeVor 1983, Int. J. Mach. Tool Des. Res. 23:
"The effect of runout on cutting geometry and forces in end milling"; Altintas, Manufacturing
Automation, ch. 2), so its chip thickness is

    h_j(φ) = max(0, H_j(φ)),  H_j(φ) = min over k = 1..N of (k·f_z·sin φ + r_j − r_{j−k}),

the term k = 1 being the simple model f_z·sin φ + r_j − r_{j−1} and k = N (r_{j−N} = r_j) the tooth
that has only the feed of a whole revolution to cut. A tooth is in contact where H_j ≥ 0: there its
edge forces act; where H_j < 0 it runs inside the surface and carries no force at all. H_j is a
concave, increasing, piecewise-linear function of sin φ, so each tooth's contact arc splits into at most
2N pieces on which h_j = m·f_z·sin φ + d (m a whole number, d a constant offset, mm): the offset enters
the force exactly as the edge term does, and each piece is integrated with the same closed-form
antiderivatives. The pieces (angles from asin) are found once per feed per tooth, not per sample.
Assumptions: every tooth enters and leaves at the nominal cutter's angles [lo, hi] (runout ≪ a_e); the
feed per tooth is the current one for all earlier teeth (quasi-static, as the rest of the model).
Consequences: over a revolution the teeth remove exactly the material fed, Σ_j h_j(φ) = N·f_z·sin φ
at every φ, so the chip part of the revolution mean is unchanged by runout; its edge part loses the arcs
where a tooth is out of contact (near φ = 0 in up milling, π in down milling, where f_z·sin φ is
smaller than a tooth's radius deficit), and at zero feed only the longest tooth rubs.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from typing import Final

from ..params import CuttingParams

TWO_PI: Final = 2.0 * math.pi  # Final: inlined by the compiler (setup.py)
_ATAN2: Final = math.atan2  # bound once (machine.py says why)


def engagement(params: CuttingParams, ae_mm: float) -> tuple[float, float]:
    """Entry and exit angle (rad) for width of cut ae_mm; an empty range (0, 0) when ae_mm ≤ 0."""
    if ae_mm <= 0.0:
        return 0.0, 0.0
    c = 1.0 - 2.0 * ae_mm / params.diameter_mm
    phi = math.pi if c <= -1.0 else math.acos(c)
    return (0.0, phi) if params.up_milling else (math.pi - phi, math.pi)


class ForceModel:
    """Angle integrals of F_f and F_fn for one set of cutting conditions; call :meth:`set_conditions`
    whenever a_p, f_z or the material scale change, then :meth:`integral` per sample."""

    def __init__(self, params: CuttingParams) -> None:
        self.params = params
        teeth = params.teeth
        self.pitch = TWO_PI / teeth
        self.teeth = teeth
        r_mm = params.runout_um * 1e-3
        self.runout = r_mm > 0.0
        theta = math.radians(params.runout_phase_deg)
        # radius offsets (mm) by loop index i: the tooth at φ0 + i·pitch trails tooth 0 by (N − i) pitches
        self._r_mm = [r_mm * math.cos(theta - ((teeth - i) % teeth) * self.pitch) for i in range(teeth)]
        # contact pieces of each tooth (loop index i): _pieces[4p : 4p + 4] = (φ_lo, φ_hi, m, d_mm) for
        # p in range(_first[i], _first[i + 1]); valid for the feed per tooth _pieces_fz_mm
        self._pieces: list[float] = []
        self._first: list[int] = [0] * (teeth + 1)
        self._pieces_fz_mm = math.nan
        self._ktc = params.ktc_n_mm2  # copies: the compiled per-sample path reads no dataclass
        self._krc = params.krc_n_mm2
        self._kte_n_mm = params.kte_n_mm  # edge coefficients, raised by flank wear (set_edge)
        self._kre_n_mm = params.kre_n_mm
        self.set_conditions(ap_mm=0.0, fz_mm=0.0, k_scale=1.0)

    def set_edge(self, kte_n_mm: float, kre_n_mm: float) -> None:
        """Edge coefficients K_te, K_re (N/mm) in place of the parameters' (a worn tool's)."""
        self._kte_n_mm = kte_n_mm
        self._kre_n_mm = kre_n_mm
        self._te = self._s * kte_n_mm
        self._re = self._s * kre_n_mm

    def set_conditions(self, *, ap_mm: float, fz_mm: float, k_scale: float) -> None:
        p = self.params
        s = ap_mm * k_scale
        self._s = s
        self._fz_mm = fz_mm
        self._a = s * p.ktc_n_mm2 * fz_mm  # a_p·K_tc·f_z
        self._b = s * p.krc_n_mm2 * fz_mm
        self._te = s * self._kte_n_mm
        self._re = s * self._kre_n_mm
        self._tc = s * p.ktc_n_mm2  # a_p·K_tc: force per mm of chip offset
        self._rc = s * p.krc_n_mm2
        if self.runout and fz_mm != self._pieces_fz_mm:
            self._build_pieces(fz_mm)

    def _build_pieces(self, fz_mm: float) -> None:
        """Contact pieces of every tooth for feed per tooth fz_mm (see the module docstring)."""
        n = self.teeth
        r = self._r_mm
        pieces: list[float] = []
        first = [0] * (n + 1)
        for i in range(n):
            d = [0.0] * (n + 1)  # d[k] = r_j − r_{j−k}; the tooth k before sits at loop index i + k
            for k in range(1, n + 1):
                d[k] = r[i] - r[(i + k) % n]
            d[n] = 0.0
            for s0, s1, m, dk in chip_envelope(fz_mm, d):
                pieces += [math.asin(s0), math.asin(s1), m, dk]
            k0 = len(pieces)
            for q in range(k0 - 4, first[i] * 4 - 4, -4):  # mirrored about π/2, in ascending order
                lo_phi, hi_phi = pieces[q], pieces[q + 1]
                pieces += [math.pi - hi_phi, math.pi - lo_phi, pieces[q + 2], pieces[q + 3]]
            first[i + 1] = len(pieces) // 4
        self._pieces = pieces
        self._first = first
        self._pieces_fz_mm = fz_mm

    def chip_pieces(self, i: int) -> list[tuple[float, float, float, float]]:
        """Contact pieces (φ_lo, φ_hi, m, d_mm) of the tooth at loop index i (a copy, for inspection)."""
        p = self._pieces
        return [(p[4 * q], p[4 * q + 1], p[4 * q + 2], p[4 * q + 3])
                for q in range(self._first[i], self._first[i + 1])]  # fmt: skip

    def _span(self, x0: float, x1: float) -> tuple[float, float]:
        """∫ (F_f, F_fn) dφ over [x0, x1] inside the engagement."""
        return span_integral(self._a, self._b, self._te, self._re, x0, x1)

    def integral(self, phi0: float, dphi: float, lo: float, hi: float) -> tuple[float, float]:
        """∫ (F_f, F_fn) dφ over the cutter rotation [phi0, phi0 + dphi] (rad, 0 ≤ phi0 < 2π, dphi < 2π),
        summed over all teeth, for the engagement range [lo, hi] ⊂ [0, π]."""
        sf = sfn = 0.0
        if hi <= lo:
            return sf, sfn
        if self.runout:
            return self._integral_runout(phi0, dphi, lo, hi)
        pitch = self.pitch
        a = phi0
        for _ in range(self.teeth):
            e = a + dphi
            if a < hi and e > lo:
                f, n = self._span(a if a > lo else lo, e if e < hi else hi)
                sf += f
                sfn += n
            if e > TWO_PI:  # the part of the arc past 2π, seen from 0
                e -= TWO_PI
                if e > lo:
                    f, n = self._span(lo, e if e < hi else hi)
                    sf += f
                    sfn += n
            a += pitch
            if a >= TWO_PI:
                a -= TWO_PI
        return sf, sfn

    def chip_integral(self, phi0: float, dphi: float, lo: float, hi: float, dx_mm: float,
                      dy_mm: float) -> tuple[float, float]:  # fmt: skip
        """:meth:`integral` with the regenerative chip h = (f_z + dx_mm) sin φ + dy_mm cos φ (mm): the
        tool point's displacement now minus one tooth period back, dx_mm along the feed (X), dy_mm
        feed-normal (Y, the force frame's), the same for every tooth. The chip force acts where h > 0 (a
        tooth the vibration has taken out of the cut cuts no chip; h has one root in [0, π), so that is
        one arc); the edge forces act over the engagement [lo, hi] as without vibration: the edge
        (ploughing) force law is a step at zero chip, and switching it with the contact would turn the
        entry of up milling (and the exit of down milling), where the chip starts from zero, into a
        one-sided relay on the vibration that the stability lobes do not have. dx_mm = dy_mm = 0 is the
        plain chip. No runout (:meth:`integral` holds it alone)."""
        if hi <= lo:
            return 0.0, 0.0
        a_mm = self._fz_mm + dx_mm
        # the contact arc [c_lo, c_hi] of h = A sin φ + B cos φ in [0, π]: h(0) = B, one root between;
        # with A > 0 the root lies within |B|/A of 0 (B < 0) or of π (B > 0), so an engagement clear of
        # that needs no arctangent
        c_lo, c_hi = 0.0, math.pi
        if dy_mm == 0.0:
            if a_mm < 0.0:
                c_hi = 0.0
        elif a_mm > 0.0 and (lo >= -dy_mm / a_mm if dy_mm < 0.0 else hi <= math.pi - dy_mm / a_mm):
            pass  # in contact over the whole engagement
        else:
            root = _ATAN2(-dy_mm, a_mm)
            if root < 0.0:
                root += math.pi
            if dy_mm > 0.0:
                c_hi = root
            else:
                c_lo = root
        s = self._s
        ktc, krc = self._ktc, self._krc
        a = s * ktc * a_mm
        b = s * krc * a_mm
        c = s * ktc * dy_mm
        d = s * krc * dy_mm
        te, re = self._te, self._re
        sf = sfn = 0.0
        pitch = self.pitch
        x0 = phi0
        for _ in range(self.teeth):
            e = x0 + dphi
            for part in range(2):
                if part == 0:  # the arc up to 2π
                    u = x0 if x0 > lo else lo
                    v = e if e < hi else hi
                else:  # the part of the arc past 2π, seen from 0
                    if e <= TWO_PI:
                        break
                    u = lo
                    v = e - TWO_PI
                    v = v if v < hi else hi
                if v <= u:
                    continue
                cu = u if u > c_lo else c_lo
                cv = v if v < c_hi else c_hi
                if cu == u and cv == v:  # in contact over the whole arc
                    f, n = _span_chip(a, b, c, d, te, re, u, v)
                else:
                    f, n = span_integral(0.0, 0.0, te, re, u, v)
                    if cv > cu:
                        fc, nc = _span_chip(a, b, c, d, 0.0, 0.0, cu, cv)
                        f += fc
                        n += nc
                sf += f
                sfn += n
            x0 += pitch
            if x0 >= TWO_PI:
                x0 -= TWO_PI
        return sf, sfn

    def _integral_runout(self, phi0: float, dphi: float, lo: float, hi: float) -> tuple[float, float]:
        """:meth:`integral` with runout: each tooth over its own contact pieces."""
        sf = sfn = 0.0
        pitch = self.pitch
        a = phi0
        for i in range(self.teeth):
            e = a + dphi
            if a < hi and e > lo:
                f, n = self.tooth_integral(i, a if a > lo else lo, e if e < hi else hi)
                sf += f
                sfn += n
            if e > TWO_PI:
                e -= TWO_PI
                if e > lo:
                    f, n = self.tooth_integral(i, lo, e if e < hi else hi)
                    sf += f
                    sfn += n
            a += pitch
            if a >= TWO_PI:
                a -= TWO_PI
        return sf, sfn

    def tooth_integral(self, i: int, x0: float, x1: float) -> tuple[float, float]:
        """∫ (F_f, F_fn) dφ of the tooth at loop index i over [x0, x1] ⊂ [0, π] with runout (N·rad)."""
        sf = sfn = 0.0
        p = self._pieces
        tc, rc = self._tc, self._rc
        a1, b1, te, re = self._a, self._b, self._te, self._re
        for q in range(self._first[i], self._first[i + 1]):
            u = p[4 * q]
            v = p[4 * q + 1]
            if u < x0:
                u = x0
            if v > x1:
                v = x1
            if v > u:
                m = p[4 * q + 2]
                d = p[4 * q + 3]
                f, n = span_integral(a1 * m, b1 * m, te + tc * d, re + rc * d, u, v)
                sf += f
                sfn += n
        return sf, sfn


def span_integral(a: float, b: float, te: float, re: float, x0: float, x1: float) -> tuple[float, float]:
    """∫ (F_f, F_fn) dφ over [x0, x1] with F_t = a·sin φ + te, F_r = b·sin φ + re (N)."""
    s1, c1, s0, c0 = math.sin(x1), math.cos(x1), math.sin(x0), math.cos(x0)
    dw = 0.5 * ((x1 - s1 * c1) - (x0 - s0 * c0))
    dq = 0.5 * (s1 * s1 - s0 * s0)
    ds = s1 - s0
    dc = c1 - c0
    return -a * dq - te * ds - b * dw + re * dc, a * dw - te * dc - b * dq - re * ds


def _span_chip(a: float, b: float, c: float, d: float, te: float, re: float, x0: float,
               x1: float) -> tuple[float, float]:  # fmt: skip
    """∫ (F_f, F_fn) dφ over [x0, x1] with F_t = a sin φ + c cos φ + te, F_r = b sin φ + d cos φ + re (N):
    :func:`span_integral` with the chip's cos φ part of the regeneration."""
    s1, c1, s0, c0 = math.sin(x1), math.cos(x1), math.sin(x0), math.cos(x0)
    dw = 0.5 * ((x1 - s1 * c1) - (x0 - s0 * c0))  # ∫ sin²
    dw2 = (x1 - x0) - dw  # ∫ cos²
    dq = 0.5 * (s1 * s1 - s0 * s0)  # ∫ sin cos
    ds = s1 - s0
    dc = c1 - c0
    return (-a * dq - c * dw2 - te * ds - b * dw - d * dq + re * dc,
            a * dw + c * dq - te * dc - b * dq - d * dw2 - re * ds)  # fmt: skip


def chip_envelope(fz_mm: float, d_mm: list[float]) -> list[tuple[float, float, float, float]]:
    """Where a tooth is in contact, as pieces (s_lo, s_hi, m, d) of s = sin φ ∈ [0, 1] on which
    H(s) = min over k of (k·fz_mm·s + d_mm[k]) (k = 1..N, d_mm[N] = 0) equals m·fz_mm·s + d ≥ 0.

    The lines' slopes grow with k, so the lower envelope is concave: it starts on the lowest intercept
    and moves to lines of ever smaller slope; H increases with s, so the contact is s ≥ the root of H.
    With fz_mm = 0, H = min d_mm[k] ≤ 0: only a tooth with H = 0 (the longest) touches, with no chip."""
    n = len(d_mm) - 1
    if fz_mm <= 0.0:
        lowest = min(d_mm[1:])
        return [(0.0, 1.0, float(n), 0.0)] if lowest >= 0.0 else []
    cur = 1
    for k in range(2, n + 1):  # lowest intercept; of equal ones the smallest slope
        if d_mm[k] < d_mm[cur]:
            cur = k
    out: list[tuple[float, float, float, float]] = []
    s = 0.0
    while True:
        s_next = 1.0
        nxt = -1
        for k in range(1, cur):  # a line of smaller slope crosses the current one further on
            sx = (d_mm[k] - d_mm[cur]) / ((cur - k) * fz_mm)
            if s < sx < s_next:  # of equal crossings the smallest slope, met first
                s_next = sx
                nxt = k
        dk = d_mm[cur]
        root = -dk / (cur * fz_mm)  # H = 0 on this line
        lo = s if s > root else root
        if s_next > lo:
            out.append((lo, s_next, float(cur), dk))
        if nxt < 0:
            return out
        s = s_next
        cur = nxt


def mean_force_per_rev(
    params: CuttingParams,
    *,
    ae_mm: float,
    ap_mm: float,
    fz_mm: float,
    k_scale: float = 1.0,
    edge_n_mm: tuple[float, float] | None = None,
) -> tuple[float, float, float]:
    """Steady-state mean over one revolution: (F_f, F_fn, F = √(F_f² + F_fn²)), eq. 18, in N.
    edge_n_mm: (K_te, K_re) in N/mm in place of the parameters' (a worn tool); None: the parameters'."""
    lo, hi = engagement(params, ae_mm)
    model = ForceModel(params)
    if edge_n_mm is not None:
        model.set_edge(edge_n_mm[0], edge_n_mm[1])
    model.set_conditions(ap_mm=ap_mm, fz_mm=fz_mm, k_scale=k_scale)
    if hi <= lo:
        return 0.0, 0.0, 0.0
    if model.runout:  # every tooth once over the engagement
        sf = sn = 0.0
        for i in range(params.teeth):
            f, n = model.tooth_integral(i, lo, hi)
            sf += f
            sn += n
        return sf / TWO_PI, sn / TWO_PI, math.hypot(sf / TWO_PI, sn / TWO_PI)
    sf, sn = model._span(lo, hi)
    scale = params.teeth / TWO_PI
    ff = sf * scale
    ffn = sn * scale
    return ff, ffn, math.hypot(ff, ffn)
