"""The view of the slide scene computed from a state snapshot, without viser: magnet gaps and their
colours, the magnets' colours (by coil current with the magnetic guide), exaggerated offsets, arrow
lengths, the status text and the workpiece profile.

Sign convention (as everywhere in millforce): slide and command positions are in µm, **+y = slide towards
the material** (a larger width of cut). The four magnets on the +y side of the slide therefore see their gap
shrink as the slide moves +y (gap = air_gap − slide), the four on the −y side see it grow (air_gap + slide).

Scales. The scene is schematic, in scene units of metres. Three exaggerations are applied and labelled in
the scene, because a 200 µm travel is invisible at machine scale:

- **air gap ×k** (GUI slider, default 100): every µm-scale distance in y — the gaps, the slide's actual
  and commanded offsets, the Y axis offset that carries the guide, the travel envelope, the width of cut
  the slide adds and the produced surface — is drawn
  ``um · 1e-6 · k`` metres. At ×100 a 10 µm move is 1 mm in the scene, 1.4 % of the nominal gap.
- **path ×10**: 1 mm of tool path is 10 mm in the scene (the workpiece slides under the tool on the X
  table, so the guide stays in view).
- **depth ×100**: the axial depth of cut a_p (the step profile) is drawn 100 mm per mm.
- **vibration ×1000** (with ``[machine.structure]`` only): the tool's vibration about the slide, 1 µm
  drawn as 1 mm, along the path (X) and towards the material (+y, the label's y), at most
  ``TOOL_VIBRATION_MAX_M`` either way (chatter's tens of µm would carry the tool out of the picture;
  the cut label's second line gives the values).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller import Scenario

Rgb = tuple[int, int, int]
Vec3 = tuple[float, float, float]

# -- scales and geometry (scene metres) --------------------------------------------------------------
DEFAULT_EXAGGERATION = 100.0
EXAGGERATION_RANGE = (1.0, 500.0)
PATH_SCALE_M_PER_MM = 0.01  # path ×10
DEPTH_SCALE_M_PER_MM = 0.1  # depth ×100: the 0.2 mm steps of a_p become 2 cm
FORCE_SCALE_M_PER_N = 0.012  # force arrow length per newton of mean force
FORCE_ARROW_MAX_M = 0.45
VIBRATION_EXAGGERATION = 1000.0  # the tool's vibration: 1 µm drawn as 1 mm
TOOL_VIBRATION_MAX_M = 0.05  # a spike or a fault must not draw an arrow across the whole scene
# the scene's update rate: viser's page renders a frame for every update it receives, and a browser
# without a GPU (software WebGL) pays for each frame in CPU the loop on the same machine may need
DEFAULT_RATE_HZ = 10.0

SLIDE_HALF_WIDTH_M = 0.06  # half of the slide's extent in y (the gap direction)
SLIDE_HALF_DEPTH_M = 0.06  # half of its extent in x
SLIDE_Z_LO_M, SLIDE_Z_HI_M = 0.36, 1.06
MAGNET_SIZE_M = (0.045, 0.05, 0.10)  # x, y (thickness), z
TOOL_TIP_Z_M = 0.02
TOOL_TOP_Z_M = 0.30
TOOL_RADIUS_M = 0.03
SPINDLE_RADIUS_M = 0.045
PART_WIDTH_M = 0.16  # extent of the workpiece in y behind its wall
TABLE_Z_M = 0.0  # workpiece bottom; the tool tip runs TOOL_TIP_Z_M above it

GREEN: Rgb = (46, 184, 92)
YELLOW: Rgb = (240, 200, 40)
RED: Rgb = (220, 40, 40)
AMBER: Rgb = (245, 150, 20)
ENVELOPE_OK: Rgb = (120, 130, 150)
SLIDE_OK: Rgb = (160, 170, 185)
SLIDE_FAULT: Rgb = (200, 55, 55)
GHOST: Rgb = (80, 160, 255)
NEAR_LIMIT_FRACTION = 0.9  # the envelope turns amber when |command| reaches 90 % of the travel


@dataclass(frozen=True)
class Magnet:
    """One electromagnet of the guide. side: +1 on the +y (material) side of the slide, −1 opposite;
    x_m, z_m: its centre along the slide (two along x, two heights per side: four per side)."""

    name: str
    side: int
    x_m: float
    z_m: float


MAGNETS: tuple[Magnet, ...] = tuple(
    Magnet(f"Y{'+' if side > 0 else '-'}{i + 1}", side, x, z)
    for side in (1, -1)
    for i, (x, z) in enumerate(((-0.03, 0.89), (0.03, 0.89), (-0.03, 0.51), (0.03, 0.51)))
)


# -- pure computations (testable without a browser) -------------------------------------------------
def magnet_gaps_um(slide_um: float, air_gap_um: float) -> list[float]:
    """Air gap at each magnet of :data:`MAGNETS`, µm: air_gap − slide on the +y side (the slide closes in
    on those magnets as it moves towards the material), air_gap + slide on the −y side."""
    return [air_gap_um - m.side * slide_um for m in MAGNETS]


def critical_gap_um(air_gap_um: float, travel_um: float) -> float:
    """The smallest gap the travel limit allows (µm): reached at the magnets the slide closes in on when
    it stands at ±travel."""
    return air_gap_um - travel_um


def _lerp_rgb(a: Rgb, b: Rgb, t: float) -> Rgb:
    return (round(a[0] + (b[0] - a[0]) * t), round(a[1] + (b[1] - a[1]) * t), round(a[2] + (b[2] - a[2]) * t))


def gap_colour(gap_um: float, nominal_um: float, critical_um: float) -> Rgb:
    """Colour of a magnet's gap: green at (or above) nominal, yellow half way, red at (or below) critical.
    A gap wider than nominal is no danger, so it stays green; NaN reads as critical."""
    if not math.isfinite(gap_um) or nominal_um <= critical_um:
        return RED
    t = min(1.0, max(0.0, (nominal_um - gap_um) / (nominal_um - critical_um)))
    return _lerp_rgb(GREEN, YELLOW, 2 * t) if t <= 0.5 else _lerp_rgb(YELLOW, RED, 2 * t - 1)


def current_colour(current_a: float, bias_a: float, max_a: float) -> Rgb:
    """Colour of a magnet by its coil current, as the gaps are coloured by their width: green at the bias,
    yellow half way to a limit of the amplifier, red at (or beyond) it, 0 A or max_a (a coil at 0 A
    pulls no more, one at max_a no harder); NaN reads as at a limit."""
    if not math.isfinite(current_a) or not (0.0 < bias_a < max_a):
        return RED
    # how far the current has gone from the bias towards the limit it moves to
    up = current_a >= bias_a
    t = min(1.0, max(0.0, (current_a - bias_a) / (max_a - bias_a) if up else (bias_a - current_a) / bias_a))
    return _lerp_rgb(GREEN, YELLOW, 2 * t) if t <= 0.5 else _lerp_rgb(YELLOW, RED, 2 * t - 1)


def magnet_colours(snap: Mapping[str, Any], gap_colours: tuple[Rgb, ...]) -> tuple[Rgb, ...]:
    """The magnets' colours: by their side's coil current with the magnetic guide (the state's ``guide``),
    by their gaps with the linear one (it has no coils)."""
    guide = snap.get("guide") or {}
    if guide.get("model") != "magnetic":
        return gap_colours
    bias = snapshot_number(guide, "bias_current_a", math.nan)
    top = snapshot_number(guide, "max_current_a", math.nan)
    by_side = {
        1: snapshot_number(guide, "coil_plus_a", math.nan),
        -1: snapshot_number(guide, "coil_minus_a", math.nan),
    }
    return tuple(current_colour(by_side[m.side], bias, top) for m in MAGNETS)


def _side_text(side: str, gap_um: float, guide: Mapping[str, Any], key: str) -> str:
    text = f"Y{side} gaps {gap_um:.0f} µm"
    if guide.get("model") == "magnetic":
        text += f" · {_fmt(guide.get(key), '.2f')} A"
    return text


def exaggerated_m(um: float, exaggeration: float) -> float:
    """A µm-scale distance in y as drawn, in scene metres: um · 1e-6 · exaggeration."""
    return um * 1e-6 * exaggeration


def envelope_colour(saturated: bool, command_um: float, travel_um: float) -> Rgb:
    """Red when the command saturates at the travel limit, amber from 90 % of the travel, grey below."""
    if saturated:
        return RED
    if math.isfinite(command_um) and abs(command_um) >= NEAR_LIMIT_FRACTION * travel_um:
        return AMBER
    return ENVELOPE_OK


def force_arrow_length_m(force_n: float) -> float:
    """Length of the force arrow (scene m): proportional to the mean force, capped; 0 when not finite."""
    if not math.isfinite(force_n):
        return 0.0
    return min(FORCE_ARROW_MAX_M, max(0.0, force_n) * FORCE_SCALE_M_PER_N)


def status_text(snap: Mapping[str, Any]) -> str:
    """The state banner: FAULT, SATURATED, PAUSED, or running (the alarm has a label of its own,
    :func:`active_alarm_text`)."""
    run = snap.get("run") or "running"
    parts: list[str] = []
    if run == "fault":
        parts.append("FAULT")
    if snap.get("saturated"):
        parts.append("SATURATED")
    if run == "paused":
        parts.append("PAUSED")
    return " · ".join(parts) if parts else "running"


def snapshot_number(snap: Mapping[str, Any], key: str, default: float = 0.0) -> float:
    """A float field; absent, None or non-finite → default (the geometry must never be NaN)."""
    v = snap.get(key)
    if v is None:
        return default
    try:
        f = float(v)
    except (TypeError, ValueError):
        return default
    return f if math.isfinite(f) else default


def _fmt(v: Any, spec: str) -> str:
    """Format a possibly missing or non-finite number (a dropout delivers NaN forces)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return "—"
    return format(f, spec) if math.isfinite(f) else "—"


@dataclass(frozen=True)
class SceneView:
    """Everything that changes with the state, computed from one snapshot; equal views need no update."""

    exaggeration: float
    carrier_y_m: float  # the Y axis offset: the carriage carries the guide (magnets, walls, envelope)
    slide_y_m: float  # the slide in the scene: axis + slide
    ghost_y_m: float  # the commanded slide position, on the carriage
    gaps_um: tuple[float, ...]
    gap_colours: tuple[Rgb, ...]
    magnet_colours: tuple[Rgb, ...]  # by coil current (magnetic guide), else by gap
    magnet_y_m: float  # |y| of the magnets' centres (they sit at the nominal gap from the centred slide)
    wall_y_m: float  # |y| of the air-gap walls (the magnets' pole faces)
    envelope_y_m: float  # |y| of the travel limits of the slide's faces
    envelope_rgb: Rgb
    slide_rgb: Rgb
    force_len_m: float
    reference_len_m: float
    table_x_m: float
    trail_len_m: float
    ap_draw_m: float
    gap_side_texts: tuple[str, str]  # the +y and the −y side (the four magnets of a side share the gap)
    force_text: str
    mode_text: str
    status: str
    alarm_text: str
    slide_text: str
    axis_text: str
    cut_text: str
    scale_text: str
    envelope_text: str
    scenario: str
    tool_offset_m: tuple[float, float] = (0.0, 0.0)  # the tool's vibration about the slide (x, y), drawn


def compute_view(snap: Mapping[str, Any], exaggeration: float, x_start_mm: float = 0.0) -> SceneView:
    """The scene for one state snapshot (docs/api.md) at an air-gap exaggeration factor. x_start_mm: the
    path position where the drawn workpiece (and the cut trail) begins."""
    k = exaggeration
    air = snapshot_number(snap, "air_gap_um", 700.0)
    travel = snapshot_number(snap, "travel_um", 200.0)
    slide = snapshot_number(snap, "slide_um")
    command = snapshot_number(snap, "command_um")
    axis = snapshot_number(snap, "axis_um")  # 0 without a hybrid axis (the guide stays on the path)
    gaps = magnet_gaps_um(slide, air)
    crit = critical_gap_um(air, travel)
    gap_rgb = tuple(gap_colour(g, air, crit) for g in gaps)
    guide = snap.get("guide") or {}
    run = snap.get("run") or "running"
    saturated = bool(snap.get("saturated"))
    x_mm = snapshot_number(snap, "x_mm")
    mode = str(snap.get("mode", "?"))
    vib = snap.get("vibration") or {}
    vx, vy = snapshot_number(vib, "x_um"), snapshot_number(vib, "towards_material_um")
    return SceneView(
        exaggeration=k,
        carrier_y_m=exaggerated_m(axis, k),
        slide_y_m=exaggerated_m(axis + slide, k),
        ghost_y_m=exaggerated_m(axis + command, k),
        gaps_um=tuple(round(g, 1) for g in gaps),
        gap_colours=gap_rgb,
        magnet_colours=magnet_colours(snap, gap_rgb),
        magnet_y_m=SLIDE_HALF_WIDTH_M + exaggerated_m(air, k) + MAGNET_SIZE_M[1] / 2,
        wall_y_m=SLIDE_HALF_WIDTH_M + exaggerated_m(air, k),
        envelope_y_m=SLIDE_HALF_WIDTH_M + exaggerated_m(travel, k),
        envelope_rgb=envelope_colour(saturated, command, travel),
        slide_rgb=SLIDE_FAULT if run == "fault" else SLIDE_OK,
        force_len_m=force_arrow_length_m(snapshot_number(snap, "force_n", math.nan)),
        reference_len_m=force_arrow_length_m(snapshot_number(snap, "reference_n", math.nan)),
        table_x_m=-x_mm * PATH_SCALE_M_PER_MM,
        trail_len_m=max(0.0, (x_mm - x_start_mm) * PATH_SCALE_M_PER_MM),
        ap_draw_m=snapshot_number(snap, "ap_mm", 2.0) * DEPTH_SCALE_M_PER_MM,
        gap_side_texts=(
            _side_text("+", air - slide, guide, "coil_plus_a"),
            _side_text("−", air + slide, guide, "coil_minus_a"),
        ),
        force_text=f"F {_fmt(snap.get('force_n'), '.2f')} N (ref {_fmt(snap.get('reference_n'), '.2f')} N)",
        mode_text=f"mode: {mode}",
        status=status_text(snap),
        alarm_text=active_alarm_text(snap),
        slide_text=(
            f"slide {_fmt(snap.get('slide_um'), '+.1f')} µm"
            f" · command {_fmt(snap.get('command_um'), '+.1f')} µm"
        ),
        axis_text=(
            f"Y axis {_fmt(snap.get('axis_um'), '+.1f')} µm"
            f" · tool {_fmt(snap.get('radial_um'), '+.1f')} µm"
            f" · {(snap.get('coordination') or {}).get('mode', '—')}"
        ),
        cut_text=(
            f"x {_fmt(snap.get('x_mm'), '.1f')} mm · ap {_fmt(snap.get('ap_mm'), '.2f')} mm"
            f" · ae {_fmt(snap.get('ae_mm'), '.3f')} mm"
            # a vibrating tool: its displacement, the second line (a rigid tool has none to give)
            + (
                f"\nvibration ×{VIBRATION_EXAGGERATION:g}: x {vx:+.2f} · y {vy:+.2f} µm"
                if vib.get("structure")
                else ""
            )
        ),
        scale_text=(
            f"air gap ×{k:g} · path ×{1e3 * PATH_SCALE_M_PER_MM:g} · depth ×{1e3 * DEPTH_SCALE_M_PER_MM:g}"
        ),
        envelope_text=f"travel ±{travel:.0f} µm",
        scenario=str(snap.get("scenario") or ""),
        tool_offset_m=(vibration_m(vx), vibration_m(vy)),
    )


def vibration_m(um: float) -> float:
    """A vibration displacement (µm) as drawn (scene m): ×VIBRATION_EXAGGERATION, clipped to
    ±TOOL_VIBRATION_MAX_M."""
    return max(-TOOL_VIBRATION_MAX_M, min(TOOL_VIBRATION_MAX_M, um * 1e-6 * VIBRATION_EXAGGERATION))


@dataclass(frozen=True)
class PartProfile:
    """The workpiece as drawn: columns (x_mm, ap_mm, ae_base_mm) along the path, where ae_base is the width
    of cut with the slide centred (ae0 + the geometry's offset); two columns at one x make a step."""

    columns: tuple[tuple[float, float, float], ...]

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> PartProfile:
        wp, op = scenario.workpiece, scenario.operating
        bps = sorted({*wp.ap_mm.breakpoints(), *wp.ae_offset_mm.breakpoints()})
        x0 = op.x_start_mm
        if wp.repeat_mm > 0:
            x1 = x0 + wp.repeat_mm
        else:
            run_mm = op.feed_mm_s * (scenario.duration_s or scenario.default_duration_s)
            x1 = max([x0 + run_mm, *bps]) + 5.0
        xs = [x0, *(b for b in bps if x0 < b < x1), x1]
        cols: list[tuple[float, float, float]] = []
        for x in xs:
            # the limit from the left, then the value at x: differing → a vertical step face at x
            left = (x, wp.ap_mm(x - 1e-9), op.ae0_mm + wp.ae_offset_mm(x - 1e-9))
            right = (x, wp.ap_mm(x), op.ae0_mm + wp.ae_offset_mm(x))
            if x > x0 and left != right:
                cols.append(left)
            cols.append(right)
        return cls(tuple(cols))

    @classmethod
    def flat(cls, x0_mm: float, length_mm: float, ap_mm: float, ae_mm: float) -> PartProfile:
        return cls(((x0_mm, ap_mm, ae_mm), (x0_mm + length_mm, ap_mm, ae_mm)))

    def mesh(self, exaggeration: float) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (V, 3) and triangles (F, 3) of the part in table coordinates (scene m): x along the
        path, the wall facing the tool at y = r_tool − ae_base (exaggerated like the slide, so the tool
        overlaps the part by the drawn width of cut), top at the tool tip + a_p (depth scale)."""
        verts: list[Vec3] = []
        for x_mm, ap, ae in self.columns:
            x = x_mm * PATH_SCALE_M_PER_MM
            # capped so a large factor cannot push the wall through the tool's far side
            y_wall = TOOL_RADIUS_M - min(exaggerated_m(ae * 1e3, exaggeration), 1.9 * TOOL_RADIUS_M)
            y_back = TOOL_RADIUS_M + PART_WIDTH_M
            top = TOOL_TIP_Z_M + ap * DEPTH_SCALE_M_PER_MM
            verts += [(x, y_wall, TABLE_Z_M), (x, y_wall, top), (x, y_back, top), (x, y_back, TABLE_Z_M)]
        faces: list[tuple[int, int, int]] = []
        for c in range(len(self.columns) - 1):
            a, b = 4 * c, 4 * (c + 1)
            for i in range(4):  # wall, top, back, bottom strips between two columns
                j = (i + 1) % 4
                faces += [(a + i, b + i, b + j), (a + i, b + j, a + j)]
        last = 4 * (len(self.columns) - 1)
        faces += [(0, 1, 2), (0, 2, 3), (last, last + 2, last + 1), (last, last + 3, last + 2)]
        return np.asarray(verts, dtype=np.float32), np.asarray(faces, dtype=np.uint32)


# -- the alarm's text ---------------------------------------------------------------------------------
# the alarm is wrapped to lines that fit the narrowest view at its size (0.7: 5.5 px a character), a longer
# one is cut (the dashboard's banner shows it whole)
ALARM_LINE_CHARS = 40
ALARM_LINES = 2


def active_alarm_text(snap: Mapping[str, Any]) -> str:
    """The newest alarm that is still active and unacknowledged, wrapped to at most ALARM_LINES lines of
    ALARM_LINE_CHARS ('' when none; a longer text ends in '…')."""
    alarms = [a for a in (snap.get("alarms") or [])
              if not a.get("acknowledged") and a.get("active", True)]  # fmt: skip
    if not alarms:
        return ""
    a = alarms[-1]
    text = f"{a.get('kind', 'alarm')}: {a.get('message', '')}"
    return "\n".join(textwrap.wrap(text, ALARM_LINE_CHARS, max_lines=ALARM_LINES, placeholder=" …"))


def surface_segments(x_mm: Any, radial_um: Any, exaggeration: float, z_m: float = TOOL_TIP_Z_M) -> np.ndarray:
    """Line segments (S, 2, 3) in table coordinates (scene m) of a contour along the path: at x, the
    place the tool's far edge reached at radial position r (µm; the produced surface, or the plan), y =
    r_tool + r exaggerated like the slide, at height z_m. NaN (fresh stock) breaks the line."""
    x = np.asarray(x_mm, dtype=float) * PATH_SCALE_M_PER_MM
    r = np.asarray(radial_um, dtype=float)
    y = TOOL_RADIUS_M + r * 1e-6 * exaggeration
    pts = np.stack([x, y, np.full(len(x), z_m)], axis=1)
    ok = np.isfinite(y[:-1]) & np.isfinite(y[1:])
    return np.stack([pts[:-1][ok], pts[1:][ok]], axis=1).astype(np.float32)
