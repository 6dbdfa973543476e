"""Viser 3D scene of the magnetically guided Z-slide: where it sits in the air gap, where it is commanded,
how close it is to its travel limits, and what the tool is doing. What is drawn is computed in
:mod:`app.scene.view`; this module owns the viser server and its handles.

Threading. :class:`SlideScene` owns one updater thread that, ``rate_hz`` times a second (default 10),
reads the newest snapshot from ``state_fn`` (the live loop's latest state, never per control step),
and — only while a browser is connected, and only what visibly changed — applies it in one short
``server.atomic()`` block. Viser runs its own server thread; handle assignments queue messages to it.

Starting it from the service (``millforce serve``)::

    from app.scene.viser_scene import SlideScene
    scene = SlideScene(state_fn=loop.latest_state, host="0.0.0.0", port=8081)  # creates a ViserServer
    scene.start()
    scene.port   # the port viser really bound (it moves to the next free port silently when busy)
    scene.url    # e.g. "http://127.0.0.1:8081" — what GET /api/scene returns / the dashboard iframes
    ...
    scene.stop() # joins the updater thread and stops the server it created

or pass an existing ``viser.ViserServer`` as ``server=`` (then ``stop()`` leaves that server running).
``state_fn`` returns the dict of docs/api.md ``GET /api/state`` (or None before the loop has a state);
keys used: slide_um, command_um, travel_um, air_gap_um, guide (the magnets are coloured by their coil
current with the magnetic guide, by their gap with the linear one), force_n, reference_n, saturated,
mode, x_mm, ap_mm, ae_mm, scenario, run ("running" | "paused" | "fault"; missing = running) and alarms.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any, Literal, get_args

import numpy as np
import viser

from app.scene.labels import (
    AXES_LENGTH_M,
    AXES_ORIGIN_M,
    CAMERA_LOOK_AT,
    CAMERA_POSITION,
    CAMERA_UP,
    label_specs,
)
from app.scene.view import (
    DEFAULT_EXAGGERATION,
    DEFAULT_RATE_HZ,
    ENVELOPE_OK,
    EXAGGERATION_RANGE,
    GHOST,
    GREEN,
    MAGNET_SIZE_M,
    MAGNETS,
    PATH_SCALE_M_PER_MM,
    SLIDE_HALF_DEPTH_M,
    SLIDE_HALF_WIDTH_M,
    SLIDE_OK,
    SLIDE_Z_HI_M,
    SLIDE_Z_LO_M,
    SPINDLE_RADIUS_M,
    TABLE_Z_M,
    TOOL_RADIUS_M,
    TOOL_TIP_Z_M,
    TOOL_TOP_Z_M,
    PartProfile,
    SceneView,
    compute_view,
    exaggerated_m,
    snapshot_number,
    surface_segments,
)
from controller import Scenario, builtin_names, load_scenario

log = logging.getLogger(__name__)

# viser's names for where a label hangs from its position (SceneApi.add_label spells them out as a Literal);
# LabelSpec carries the name as a str, checked here once per label
Anchor = Literal["top-left", "top-center", "top-right", "center-left", "center-center", "center-right",
                 "bottom-left", "bottom-center", "bottom-right"]  # fmt: skip
_ANCHORS: dict[str, Anchor] = {a: a for a in get_args(Anchor)}

SAME_M = 1e-4  # a float property that moved less than this (scene m) is not sent again
_UNSENT = object()


def _same(a: Any, b: Any) -> bool:
    """Equal, or nested floats all within SAME_M of each other (colours and texts compare exactly)."""
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= SAME_M
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


SURFACE_EVERY_S = 1.0  # wall time between two reads of the produced surface
SURFACE_RGB = (90, 200, 255)  # the produced surface on the part
PLANNED_RGB = (242, 204, 96)  # the planned contour


@functools.lru_cache(maxsize=16)
def builtin_scenario(name: str) -> Scenario | None:
    """The built-in scenario of that name (for its workpiece profile), None for an inline one."""
    return load_scenario(name) if name in builtin_names() else None


# -- the scene ---------------------------------------------------------------------------------------
class SlideScene:
    """Mirrors the loop state into a viser scene (see the module docstring for scales and start-up).

    server: an existing ViserServer, or None to create one on host:port (then owned, stopped by stop()).
    state_fn: returns the newest snapshot dict (docs/api.md) or None; called from the updater thread.
    scenario_fn: name → Scenario for the workpiece drawing (default: the built-in scenarios); when it
    returns None the part is drawn flat from the snapshot's ap_mm / ae_mm.
    rate_hz: update rate of the scene (the loop's own rate does not matter: latest state wins).
    surface_fn: returns the produced surface against the plan (``x_mm``, ``surface_um``, ``planned_um``:
    app.live.surface.read_surface) or None; drawn on the part every SURFACE_EVERY_S. None: not drawn.

    ``handles`` maps names to viser handles (slide, ghost, magnet/Y+1, gap/Y+1, wall/+y, envelope/+y,
    force, reference, table, part, trail, and the labels of :func:`app.scene.labels.label_specs`:
    label/status, label/alarm, label/mode, label/slide, label/force, label/gap/+y, label/gap/-y, …;
    carriage (the Y axis), surface, planned) so
    tests can read positions, colours and texts.
    """

    def __init__(
        self,
        server: viser.ViserServer | None = None,
        state_fn: Callable[[], Mapping[str, Any] | None] | None = None,
        *,
        host: str = "127.0.0.1",
        port: int = 8081,
        rate_hz: float = DEFAULT_RATE_HZ,
        exaggeration: float = DEFAULT_EXAGGERATION,
        scenario_fn: Callable[[str], Scenario | None] = builtin_scenario,
        surface_fn: Callable[[], Mapping[str, Any] | None] | None = None,
    ) -> None:
        if state_fn is None:
            raise ValueError("SlideScene needs a state_fn returning the latest state snapshot")
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self._owns_server = server is None
        self.server: viser.ViserServer = server or viser.ViserServer(
            host=host, port=port, label="millforce · Z-slide in the magnetic guide", verbose=False
        )
        self.state_fn = state_fn
        self.scenario_fn = scenario_fn
        self.surface_fn = surface_fn
        self._surface_at = -math.inf  # wall time (monotonic) of the last surface drawn
        self._surface_k = math.nan  # the exaggeration it was drawn at
        self.period_s = 1.0 / rate_hz
        self.handles: dict[str, Any] = {}
        self.last_view: SceneView | None = None
        self.updates_applied = 0
        self._lock = threading.Lock()  # update_once from a test and the updater thread never interleave
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._part_key: tuple[str, float] | None = None
        self._x_start_mm = 0.0
        self._sent: dict[tuple[str, str], Any] = {}  # (handle key, attribute) → the value last sent
        self._build(exaggeration)

    # -- addresses ---------------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port viser really bound (read back: viser moves to the next free port silently)."""
        return self.server.get_port()

    @property
    def url(self) -> str:
        """http URL of the scene page; a wildcard bind address is reported as loopback."""
        host = self.server.get_host()
        if host in ("0.0.0.0", "::", ""):
            host = "127.0.0.1"
        return f"http://{host}:{self.port}"

    # -- static scene ------------------------------------------------------------------------------
    def _build(self, exaggeration: float) -> None:
        sc = self.server.scene
        h = self.handles
        # the dashboard embeds the scene in a small iframe: the panel (one slider) starts minimised to a
        # strip at the right edge (labels.VISER_PANEL_STRIP_PX), leaving the rest to the scene; a click
        # expands it. No logo: it would sit in the bottom-left corner, on the readouts. viser ≥ 1.1
        # docks and minimises through main_panel; before, control_layout="collapsible" came closest.
        gui = self.server.gui
        docks = hasattr(type(gui), "main_panel")
        gui.configure_theme(control_layout="floating" if docks else "collapsible", control_width="small",
                            dark_mode=True, show_logo=False, show_share_button=False)  # fmt: skip
        if docks:
            gui.main_panel.dock_right()
            gui.main_panel.minimize()
        cam = self.server.initial_camera
        cam.position, cam.look_at, cam.up = CAMERA_POSITION, CAMERA_LOOK_AT, CAMERA_UP

        lo, hi = EXAGGERATION_RANGE
        h["gui/exaggeration"] = self.server.gui.add_slider(
            "air gap ×", min=lo, max=hi, step=1.0, initial_value=float(exaggeration),
            hint="Exaggeration of all µm-scale distances in y (gaps, slide offset, travel, width of cut)",
        )  # fmt: skip

        sc.add_light_ambient("/light/ambient", intensity=0.6)
        sc.add_light_directional("/light/key", intensity=1.6, position=(1.5, -1.0, 2.0))
        sc.add_grid("/floor", width=2.0, height=2.0, cell_size=0.1, section_size=0.5,
                    position=(0.0, 0.0, -0.06))  # fmt: skip
        sc.add_frame("/axes", axes_length=AXES_LENGTH_M, axes_radius=0.006, position=AXES_ORIGIN_M)
        for s in (-1, 1):  # X rails under the table, Y rails above the guide carrying the Z housing
            sc.add_box(f"/rail/x{s:+d}", color=(90, 95, 105), dimensions=(1.9, 0.04, 0.03),
                       position=(0.0, 0.1 + s * 0.2, -0.045))  # fmt: skip
            sc.add_box(f"/rail/y{s:+d}", color=(90, 95, 105), dimensions=(0.04, 1.2, 0.04),
                       position=(s * 0.16, 0.0, 1.21))  # fmt: skip
        # the Y carriage (the conventional axis) carries the guide: its offset moves carriage, magnets, walls,
        # envelope and slide together, drawn at the slide's scale
        h["carriage"] = sc.add_box("/carriage/y", color=(110, 115, 125), dimensions=(0.40, 0.36, 0.06),
                                   position=(0, 0, 1.15))  # fmt: skip

        # the slide assembly moves as one node: body, spindle, tool and force arrows are its children
        h["slide"] = sc.add_frame("/slide", show_axes=False)
        zc = (SLIDE_Z_LO_M + SLIDE_Z_HI_M) / 2
        h["slide/body"] = sc.add_box(
            "/slide/body", color=SLIDE_OK, position=(0.0, 0.0, zc),
            dimensions=(2 * SLIDE_HALF_DEPTH_M, 2 * SLIDE_HALF_WIDTH_M, SLIDE_Z_HI_M - SLIDE_Z_LO_M),
        )  # fmt: skip
        h["spindle"] = sc.add_cylinder(
            "/slide/spindle", radius=SPINDLE_RADIUS_M, height=SLIDE_Z_LO_M - TOOL_TOP_Z_M,
            color=(70, 75, 85), position=(0.0, 0.0, (SLIDE_Z_LO_M + TOOL_TOP_Z_M) / 2),
        )  # fmt: skip
        h["tool"] = sc.add_cylinder(
            "/slide/tool", radius=TOOL_RADIUS_M, height=TOOL_TOP_Z_M - TOOL_TIP_Z_M, color=(215, 175, 60),
            position=(0.0, 0.0, (TOOL_TOP_Z_M + TOOL_TIP_Z_M) / 2),
        )  # fmt: skip
        h["ghost"] = sc.add_box(
            "/ghost", color=GHOST, opacity=0.25, position=(0.0, 0.0, zc), cast_shadow=False,
            dimensions=(2 * SLIDE_HALF_DEPTH_M + 0.004, 2 * SLIDE_HALF_WIDTH_M,
                        SLIDE_Z_HI_M - SLIDE_Z_LO_M + 0.004),
        )  # fmt: skip

        for m in MAGNETS:
            h[f"magnet/{m.name}"] = sc.add_box(f"/magnet/{m.name}", color=GREEN, dimensions=MAGNET_SIZE_M)
            h[f"gap/{m.name}"] = sc.add_box(
                f"/gap/{m.name}", color=GREEN, opacity=0.45, cast_shadow=False,
                dimensions=(MAGNET_SIZE_M[0], 0.01, MAGNET_SIZE_M[2]),
            )  # fmt: skip
        wall_dims = (2 * SLIDE_HALF_DEPTH_M + 0.04, 0.002, SLIDE_Z_HI_M - SLIDE_Z_LO_M + 0.06)
        env_dims = (2 * SLIDE_HALF_DEPTH_M + 0.02, 0.002, SLIDE_Z_HI_M - SLIDE_Z_LO_M + 0.03)
        for tag in ("+y", "-y"):
            h[f"wall/{tag}"] = sc.add_box(f"/wall/{tag}", color=(120, 190, 255), opacity=0.3,
                                          dimensions=wall_dims, cast_shadow=False)  # fmt: skip
            h[f"envelope/{tag}"] = sc.add_box(f"/envelope/{tag}", color=ENVELOPE_OK, opacity=0.55,
                                              dimensions=env_dims, cast_shadow=False)  # fmt: skip

        # force on the tool from the material: it pushes the tool out of the cut, towards −y
        fz = TOOL_TIP_Z_M + 0.05
        h["force"] = sc.add_arrows("/slide/force", points=np.zeros((1, 2, 3), np.float32),
                                   colors=(235, 110, 30), shaft_radius=0.008, head_radius=0.02,
                                   head_length=0.04)  # fmt: skip
        h["reference"] = sc.add_arrows("/slide/reference", points=np.zeros((1, 2, 3), np.float32),
                                       colors=(150, 150, 160), shaft_radius=0.003, head_radius=0.01,
                                       head_length=0.02)  # fmt: skip
        self._force_z_m = fz

        # the X table carries the workpiece under the tool; its x follows the tool's path position
        h["table"] = sc.add_frame("/table", show_axes=False)
        h["trail"] = sc.add_box("/table/trail", color=(235, 110, 30), dimensions=(0.001, 0.006, 0.006))
        h["surface"] = h["planned"] = None  # the produced surface and the plan (line segments on the part)

        # every label stands at its world position in one flat group (labels.label_specs places them so
        # that none overlaps another at the default camera); texts and positions follow each update
        start = compute_view({}, exaggeration)
        for spec in label_specs(start):
            h[spec.key] = sc.add_label("/" + spec.key, spec.text, position=spec.position,
                                       font_screen_scale=spec.font_screen_scale,
                                       anchor=_ANCHORS[spec.anchor], visible=spec.visible)  # fmt: skip

    def _ensure_part(self, scenario: str, snap: Mapping[str, Any], k: float) -> None:
        """(Re)build the workpiece mesh when the scenario or the exaggeration changes (its wall depends
        on k)."""
        key = (scenario, k)
        if key == self._part_key:
            return
        sc_obj = self.scenario_fn(scenario) if scenario else None
        if sc_obj is not None:
            profile = PartProfile.from_scenario(sc_obj)
        else:  # unknown geometry: a flat part at the present depth and width of cut (slide taken out)
            x = snapshot_number(snap, "x_mm")
            ae_base = snapshot_number(snap, "ae_mm", 0.2) - snapshot_number(snap, "slide_um") * 1e-3
            profile = PartProfile.flat(x - 10.0, 70.0, snapshot_number(snap, "ap_mm", 2.0), ae_base)
        self._x_start_mm = profile.columns[0][0]
        verts, faces = profile.mesh(k)
        self.handles["part"] = self.server.scene.add_mesh_simple(
            "/table/part", verts, faces, color=(175, 185, 200), flat_shading=True, side="double"
        )
        # the nominal tool path along the part, at the tool tip, with the slide centred
        x0, x1 = profile.columns[0][0] * PATH_SCALE_M_PER_MM, profile.columns[-1][0] * PATH_SCALE_M_PER_MM
        self.handles["path"] = self.server.scene.add_line_segments(
            "/table/path", np.array([[[x0, 0.0, TOOL_TIP_Z_M], [x1, 0.0, TOOL_TIP_Z_M]]], np.float32),
            colors=(60, 60, 70), thickness=2.0, thickness_units="screen",
        )  # fmt: skip
        # the X table plate under the part, moving with it
        self.handles["plate"] = self.server.scene.add_box(
            "/table/plate", color=(150, 140, 125), dimensions=(x1 - x0 + 0.2, 0.4, 0.02),
            position=((x0 + x1) / 2, 0.08, TABLE_Z_M - 0.011),
        )  # fmt: skip
        self._part_key = key

    # -- updates -----------------------------------------------------------------------------------
    def update_once(self, snapshot: Mapping[str, Any] | None = None) -> bool:
        """Apply one snapshot (default: ``state_fn()``) to the scene, whether or not a client is
        connected. Returns False when there was no state or nothing visible changed."""
        snap = self.state_fn() if snapshot is None else snapshot
        if snap is None:
            return False
        k = float(self.handles["gui/exaggeration"].value)
        with self._lock:
            scenario = str(snap.get("scenario") or "")
            self._ensure_part(scenario, snap, k)
            self._update_surface(k)
            view = compute_view(snap, k, self._x_start_mm)
            if view == self.last_view:
                return False
            with self.server.atomic():
                self._apply(view)
            self.last_view = view
            self.updates_applied += 1
            return True

    def _set(self, key: str, attr: str, value: Any) -> None:
        """Assign ``handles[key].attr = value`` unless the browser has it already: every assignment is a
        message that viser encodes and every browser renders a frame for. Floats count as unchanged
        within SAME_M (0.1 mm in the scene: far below a pixel at any view the dashboard shows)."""
        was = self._sent.get((key, attr), _UNSENT)
        if was is not _UNSENT and _same(was, value):
            return
        setattr(self.handles[key], attr, np.asarray(value, np.float32) if attr == "points" else value)
        self._sent[(key, attr)] = value

    def _update_surface(self, k: float) -> None:
        """Redraw the produced surface and the plan on the part (every SURFACE_EVERY_S, or at once when
        the exaggeration changed)."""
        now = time.monotonic()
        if self.surface_fn is None or (k == self._surface_k and now - self._surface_at < SURFACE_EVERY_S):
            return
        self._surface_at, self._surface_k = now, k
        try:
            prof = self.surface_fn()
        except Exception:  # the loop may be busy or stopping: keep what is drawn
            log.debug("surface read failed", exc_info=True)
            return
        if not prof or len(prof["x_mm"]) < 2:
            return
        surf = [math.nan if v is None else v for v in prof["surface_um"]]
        for name, values, rgb, z in (
            ("surface", surf, SURFACE_RGB, TOOL_TIP_Z_M + 0.004),
            ("planned", prof["planned_um"], PLANNED_RGB, TOOL_TIP_Z_M + 0.002),
        ):
            segs = surface_segments(prof["x_mm"], values, k, z)
            if len(segs):
                self.handles[name] = self.server.scene.add_line_segments(
                    f"/table/{name}", segs, colors=rgb, thickness=3.0, thickness_units="screen"
                )

    def _apply(self, v: SceneView) -> None:
        zc = (SLIDE_Z_LO_M + SLIDE_Z_HI_M) / 2
        put = self._set
        cy = v.carrier_y_m
        put("carriage", "position", (0.0, cy, 1.15))
        put("slide", "position", (0.0, v.slide_y_m, 0.0))
        put("slide/body", "color", v.slide_rgb)
        put("ghost", "position", (0.0, v.ghost_y_m, zc))
        for m, gap, rgb, coil in zip(MAGNETS, v.gaps_um, v.gap_colours, v.magnet_colours, strict=True):
            gap_m = exaggerated_m(gap, v.exaggeration)
            face = v.slide_y_m + m.side * SLIDE_HALF_WIDTH_M  # the slide's face towards this magnet
            put(f"magnet/{m.name}", "position", (m.x_m, cy + m.side * v.magnet_y_m, m.z_m))
            put(f"magnet/{m.name}", "color", coil)
            put(f"gap/{m.name}", "position", (m.x_m, face + m.side * gap_m / 2, m.z_m))
            put(f"gap/{m.name}", "dimensions", (MAGNET_SIZE_M[0], max(gap_m, 1e-4), MAGNET_SIZE_M[2]))
            put(f"gap/{m.name}", "color", rgb)
        for s, tag in ((1, "+y"), (-1, "-y")):
            put(f"wall/{tag}", "position", (0.0, cy + s * v.wall_y_m, zc))
            put(f"envelope/{tag}", "position", (0.0, cy + s * v.envelope_y_m, zc))
            put(f"envelope/{tag}", "color", v.envelope_rgb)
        fz = self._force_z_m
        put("force", "points", (((0.0, 0.0, fz), (0.0, -v.force_len_m, fz)),))
        put("reference", "points", (((0.0, 0.0, fz + 0.025), (0.0, -v.reference_len_m, fz + 0.025)),))
        put("tool", "position", (*v.tool_offset_m, (TOOL_TOP_Z_M + TOOL_TIP_Z_M) / 2))
        put("table", "position", (v.table_x_m, 0.0, 0.0))
        put("trail", "dimensions", (max(v.trail_len_m, 1e-4), 0.006, 0.006))
        # the trail runs from the part's start to the present path position (part-local coordinates)
        put("trail", "position", (-v.table_x_m - v.trail_len_m / 2, 0.0, TOOL_TIP_Z_M))
        for spec in label_specs(v):
            put(spec.key, "text", spec.text)
            put(spec.key, "position", spec.position)
            put(spec.key, "visible", spec.visible)  # a label with nothing to say (no alarm) is not drawn

    # -- the updater thread ------------------------------------------------------------------------
    def start(self) -> None:
        """Start the updater thread (idempotent)."""
        if self._thread is not None and self._thread.is_alive():
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="millforce-scene", daemon=True)
        self._thread.start()

    def stop_updates(self) -> None:
        """Stop and join the updater thread, leaving the server (and the scene as last drawn) up."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def stop(self) -> None:
        """Stop and join the updater thread; stop the viser server too if this scene created it."""
        self.stop_updates()
        if self._owns_server:
            self.server.stop()

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            # nobody watching: viser keeps the last state for late joiners, nothing to send meanwhile
            if self.server.get_clients():
                try:
                    self.update_once()
                except Exception:  # a bad snapshot must not kill the view for the rest of the session
                    log.exception("scene update failed")
            next_t += self.period_s
            now = time.monotonic()
            if next_t < now:  # fell behind (GIL held by the loop): skip, never burst to catch up
                next_t = now
            self._stop.wait(next_t - now)
