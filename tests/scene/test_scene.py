"""The viser scene of the Z-slide: pure geometry/colour functions, and a real ViserServer on a loopback port
driven into known states (slide at +150 µm, at the +200 µm limit saturated, in fault), asserting the scene
handles' positions, colours and labels against values computed here by hand."""

from __future__ import annotations

import contextlib
import dataclasses
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import msgspec
import pytest
import viser
from websockets.sync.client import connect

from app.scene import view, viser_scene
from controller import Simulator, load_scenario

K = 100.0  # the default exaggeration the scene starts with
CAMERA_MESSAGE = {
    "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [1.0, -0.5, 1.0], "fov": 1.0,
    "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800, "look_at": [0.0, 0.0, 0.5],
    "up_direction": [0.0, 0.0, 1.0],
}  # fmt: skip


def free_port() -> int:
    """A port that was free a moment ago on the loopback interface."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def server() -> Iterator[viser.ViserServer]:
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield srv
    srv.stop()


def demo_snapshot(**override: Any) -> dict[str, Any]:
    """A real snapshot of the demo scenario (all keys as the loop delivers them), fields overridden."""
    sim = Simulator(load_scenario("demo"))
    sim.set_coordination(mode="slide")  # the slide alone: the Y axis stays at 0
    for _ in range(50):
        sim.step()
    snap = sim.snapshot()
    snap.update(run="running", alarms=[])
    snap.update(override)
    return snap


@contextlib.contextmanager
def ws_client(port: int) -> Iterator[None]:
    """A minimal viser websocket client (what a browser tab is to the server), draining its messages."""
    ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"])  # type: ignore[list-item]
    # viser counts a client as connected once it has reported its camera, as the browser does first
    ws.send(msgspec.msgpack.encode(CAMERA_MESSAGE))

    def drain() -> None:
        with contextlib.suppress(Exception):
            while True:
                ws.recv()

    t = threading.Thread(target=drain, daemon=True)
    t.start()
    try:
        yield
    finally:
        ws.close()
        t.join(timeout=2)


def y_of(handle: Any) -> float:
    return float(handle.position[1])


# -- pure functions ---------------------------------------------------------------------------------
def test_magnet_gaps_follow_the_slide() -> None:
    gaps = view.magnet_gaps_um(150.0, 700.0)
    assert len(gaps) == 8
    for m, g in zip(view.MAGNETS, gaps, strict=True):
        assert g == (550.0 if m.side > 0 else 850.0)
    assert sum(m.side > 0 for m in view.MAGNETS) == 4  # four magnets on each side


def test_gap_colour_runs_green_yellow_red() -> None:
    assert view.gap_colour(700, 700, 500) == view.GREEN
    assert view.gap_colour(900, 700, 500) == view.GREEN  # wider than nominal is no danger
    assert view.gap_colour(600, 700, 500) == view.YELLOW
    assert view.gap_colour(500, 700, 500) == view.RED
    assert view.gap_colour(450, 700, 500) == view.RED
    assert view.gap_colour(float("nan"), 700, 500) == view.RED
    # a quarter of the way: half way from green to yellow
    mid = tuple(round((a + b) / 2) for a, b in zip(view.GREEN, view.YELLOW, strict=True))
    assert view.gap_colour(650, 700, 500) == mid


def test_current_colour_runs_green_yellow_red_towards_either_limit() -> None:
    assert view.current_colour(2.0, 2.0, 4.0) == view.GREEN  # the bias
    assert view.current_colour(3.0, 2.0, 4.0) == view.YELLOW  # half way up to the amplifier's limit
    assert view.current_colour(1.0, 2.0, 4.0) == view.YELLOW  # half way down to 0 A
    assert view.current_colour(4.0, 2.0, 4.0) == view.RED
    assert view.current_colour(0.0, 2.0, 4.0) == view.RED
    assert view.current_colour(float("nan"), 2.0, 4.0) == view.RED
    green_yellow = tuple(round((a + b) / 2) for a, b in zip(view.GREEN, view.YELLOW, strict=True))
    assert view.current_colour(2.5, 2.0, 4.0) == green_yellow
    assert view.current_colour(1.5, 2.0, 4.0) == green_yellow


def test_exaggeration_makes_10_um_visible() -> None:
    assert view.exaggerated_m(10.0, K) == pytest.approx(1e-3)  # 1 mm in the scene
    assert view.exaggerated_m(-200.0, 250.0) == pytest.approx(-0.05)


def test_envelope_and_force_arrow() -> None:
    assert view.envelope_colour(True, 200.0, 200.0) == view.RED
    assert view.envelope_colour(False, 185.0, 200.0) == view.AMBER
    assert view.envelope_colour(False, -185.0, 200.0) == view.AMBER
    assert view.envelope_colour(False, 100.0, 200.0) == view.ENVELOPE_OK
    assert view.force_arrow_length_m(10.0) == pytest.approx(10.0 * view.FORCE_SCALE_M_PER_N)
    assert view.force_arrow_length_m(1e6) == view.FORCE_ARROW_MAX_M
    assert view.force_arrow_length_m(float("nan")) == 0.0


def test_part_profile_has_the_demo_steps() -> None:
    prof = view.PartProfile.from_scenario(load_scenario("demo"))
    at12 = [c for c in prof.columns if c[0] == 12.0]
    assert [c[1] for c in at12] == [2.0, 2.1]  # the axial step at x = 12 mm: a vertical face
    assert prof.columns[0][0] == 0.0 and prof.columns[-1][0] == 60.0  # one repeat of the part
    verts, faces = prof.mesh(K)
    assert verts.shape == (4 * len(prof.columns), 3) and faces.max() < len(verts)
    tops = {round(float(z), 6) for z in verts[:, 2]}
    assert round(view.TOOL_TIP_Z_M + 2.1 * view.DEPTH_SCALE_M_PER_MM, 6) in tops


# -- the scene on a real server ---------------------------------------------------------------------
def test_slide_at_plus_150(server: viser.ViserServer) -> None:
    snap = demo_snapshot(slide_um=150.0, command_um=160.0, saturated=False, force_n=9.5, reference_n=10.5)
    sc = viser_scene.SlideScene(server, lambda: snap)
    assert sc.update_once() is True
    h = sc.handles
    assert y_of(h["slide"]) == pytest.approx(150e-6 * K)
    assert y_of(h["ghost"]) == pytest.approx(160e-6 * K)
    wall = y_of(h["wall/+y"])
    assert wall == pytest.approx(view.SLIDE_HALF_WIDTH_M + 700e-6 * K)
    assert h["label/gap/+y"].text == "Y+ gaps 550 µm" and h["label/gap/-y"].text == "Y− gaps 850 µm"
    for m in view.MAGNETS:
        expect_um = 700.0 - 150.0 if m.side > 0 else 700.0 + 150.0
        gap = h[f"gap/{m.name}"]
        assert gap.dimensions[1] == pytest.approx(expect_um * 1e-6 * K)
        # the coloured gap fills exactly the space between the slide's face and the magnet's pole face
        outer = y_of(gap) + m.side * gap.dimensions[1] / 2
        assert outer == pytest.approx(m.side * wall)
        inner = y_of(gap) - m.side * gap.dimensions[1] / 2
        assert inner == pytest.approx(150e-6 * K + m.side * view.SLIDE_HALF_WIDTH_M)
        # 550 µm is 75 % of the way from nominal (700) to critical (500): half way yellow → red
        yellow_red = tuple(round((a + b) / 2) for a, b in zip(view.YELLOW, view.RED, strict=True))
        rgb = yellow_red if m.side > 0 else view.GREEN
        assert tuple(gap.color) == rgb and tuple(h[f"magnet/{m.name}"].color) == rgb
    assert tuple(h["envelope/+y"].color) == view.ENVELOPE_OK
    assert h["label/status"].text == "running"
    assert h["label/mode"].text == f"mode: {snap['mode']}"
    assert h["label/force"].text == "F 9.50 N (ref 10.50 N)"
    assert h["label/slide"].text == "slide +150.0 µm · command +160.0 µm"
    arrow = h["force"].points
    assert float(arrow[0, 1, 1] - arrow[0, 0, 1]) == pytest.approx(-9.5 * view.FORCE_SCALE_M_PER_N, rel=1e-5)
    assert "air gap ×100" in h["label/scale"].text
    # the tool's place along the path: the table carries the part so that x_mm sits under the tool
    assert float(h["table"].position[0]) == pytest.approx(-snap["x_mm"] * view.PATH_SCALE_M_PER_MM)


def test_real_simulator_at_the_limit_saturates(server: viser.ViserServer) -> None:
    sim = Simulator(load_scenario("demo"))
    sim.set_coordination(mode="slide")  # the slide alone (the Y axis on the path): its travel limits
    sim.set_tuning(reference_n=80.0)  # far beyond what the travel can reach: the command runs to +200 µm
    for _ in range(3000):
        sim.step()
    snap = sim.snapshot()
    assert snap["saturated"] and snap["slide_um"] == pytest.approx(200.0, abs=0.05)
    sc = viser_scene.SlideScene(server, sim.snapshot)
    sc.update_once()
    h = sc.handles
    assert "SATURATED" in h["label/status"].text
    assert tuple(h["envelope/+y"].color) == view.RED and tuple(h["envelope/-y"].color) == view.RED
    # the +y magnets at the critical gap 700 − 200 = 500 µm: red; the −y ones at 900 µm: green
    assert h["label/gap/+y"].text == f"Y+ gaps {700.0 - snap['slide_um']:.0f} µm"
    for m in view.MAGNETS:
        assert tuple(h[f"magnet/{m.name}"].color) == (view.RED if m.side > 0 else view.GREEN)
    # the slide's +y face sits on the travel limit
    assert y_of(h["slide"]) + view.SLIDE_HALF_WIDTH_M == pytest.approx(y_of(h["envelope/+y"]), abs=1e-5)


def test_magnetic_guide_colours_the_magnets_by_their_current(server: viser.ViserServer) -> None:
    """The magnetic guide at the +200 µm limit: the +y coils carry less than the bias (their gap is
    smaller), the −y coils more (i0·(1 ∓ 200/700) at rest); the magnets take their current's colour, the
    gaps keep theirs; the labels give the currents."""
    sc_mag = load_scenario("demo")
    guide = dataclasses.replace(sc_mag.machine.guide, model="magnetic")
    sc_mag = dataclasses.replace(sc_mag, machine=dataclasses.replace(sc_mag.machine, guide=guide))
    sim = Simulator(sc_mag)
    sim.set_coordination(mode="slide")
    sim.set_tuning(reference_n=80.0)  # far beyond the travel's reach: the command runs to +200 µm
    for _ in range(3000):
        sim.step()
    snap = sim.snapshot()
    g = snap["guide"]
    assert snap["slide_um"] == pytest.approx(200.0, abs=0.5)
    assert g["coil_plus_a"] == pytest.approx(2.0 * (1 - 200 / 700), abs=0.01)
    assert g["coil_minus_a"] == pytest.approx(2.0 * (1 + 200 / 700), abs=0.01)
    scene = viser_scene.SlideScene(server, sim.snapshot)
    scene.update_once()
    h = scene.handles
    for m in view.MAGNETS:
        current = g["coil_plus_a"] if m.side > 0 else g["coil_minus_a"]
        assert tuple(h[f"magnet/{m.name}"].color) == view.current_colour(current, 2.0, 4.0)
        gap = 700.0 - m.side * snap["slide_um"]
        assert tuple(h[f"gap/{m.name}"].color) == view.gap_colour(gap, 700.0, 500.0)
    assert tuple(h["magnet/Y+1"].color) != tuple(h["gap/Y+1"].color)  # 1.43 A: not red like its gap
    assert h["label/gap/+y"].text == f"Y+ gaps {700.0 - snap['slide_um']:.0f} µm · {g['coil_plus_a']:.2f} A"
    assert h["label/gap/-y"].text == f"Y− gaps {700.0 + snap['slide_um']:.0f} µm · {g['coil_minus_a']:.2f} A"


def test_the_vibrating_tool_is_drawn_about_the_slide_and_labelled(server: viser.ViserServer) -> None:
    """chatter-benchmark's tool vibrates ([machine.structure]): the tool stands at its displacement ×1000
    about the slide (x along the path, y into the material: +Y up milling, −Y down milling), the label
    gives the values; a rigid tool stands at the slide's axis and says nothing."""
    sim = Simulator(load_scenario("chatter-benchmark"))
    for _ in range(500):
        sim.step()
    snap = sim.snapshot()
    vib = snap["vibration"]
    side = 1.0 if sim.scenario.machine.cutting.up_milling else -1.0
    assert vib["structure"] and vib["x_um"] != 0.0  # its one mode is along the feed
    assert vib["towards_material_um"] == side * vib["y_um"]
    scene = viser_scene.SlideScene(server, sim.snapshot)
    scene.update_once()
    h = scene.handles
    x_m, y_m, _ = (float(c) for c in h["tool"].position)
    clip = view.TOOL_VIBRATION_MAX_M
    assert x_m == pytest.approx(max(-clip, min(clip, vib["x_um"] * 1e-3)), abs=1e-9)
    assert y_m == pytest.approx(max(-clip, min(clip, vib["towards_material_um"] * 1e-3)), abs=1e-9)
    line = h["label/cut"].text.split("\n")[1]
    assert line == f"vibration ×1000: x {vib['x_um']:+.2f} · y {vib['towards_material_um']:+.2f} µm"
    rigid = viser_scene.SlideScene(server, Simulator(load_scenario("demo")).snapshot)
    rigid.update_once()
    assert tuple(float(c) for c in rigid.handles["tool"].position)[:2] == (0.0, 0.0)
    assert "\n" not in rigid.handles["label/cut"].text


def test_fault_tints_and_labels(server: viser.ViserServer) -> None:
    alarm = {"kind": "fault", "message": "dynamometer dropout", "t_s": 1.2, "acknowledged": False}
    snap = demo_snapshot(run="fault", alarms=[alarm], force_n=float("nan"), slide_um=-40.0, command_um=-40.0)
    sc = viser_scene.SlideScene(server, lambda: snap)
    sc.update_once()
    h = sc.handles
    assert h["label/status"].text == "FAULT"
    assert h["label/alarm"].text == "fault: dynamometer dropout" and h["label/alarm"].visible
    assert tuple(h["slide/body"].color) == view.SLIDE_FAULT
    assert h["label/force"].text.startswith("F — N")
    assert float(abs(h["force"].points[0, 1, 1] - h["force"].points[0, 0, 1])) == 0.0
    # −40 µm: the −y magnets close in (660 µm), the +y ones open (740 µm)
    assert h["label/gap/-y"].text == "Y− gaps 660 µm" and h["label/gap/+y"].text == "Y+ gaps 740 µm"
    # clearing the fault restores the body colour
    snap2 = dict(snap, run="running", alarms=[])
    sc.update_once(snap2)
    assert tuple(h["slide/body"].color) == view.SLIDE_OK and h["label/status"].text == "running"
    assert not h["label/alarm"].visible  # the alarm's label goes with the alarm


def test_alarm_label_goes_when_acknowledged_or_inactive(server: viser.ViserServer) -> None:
    lag = {"kind": "lagging_loop", "message": "104 ms of machine time dropped", "t_s": 3.0,
           "acknowledged": False, "active": True}  # fmt: skip
    snap = demo_snapshot(alarms=[lag])
    sc = viser_scene.SlideScene(server, lambda: snap)
    sc.update_once()
    h = sc.handles
    assert h["label/alarm"].visible
    assert h["label/alarm"].text == "lagging_loop: 104 ms of machine time\ndropped"  # wrapped at a word
    sc.update_once(dict(snap, alarms=[dict(lag, acknowledged=True)]))
    assert not h["label/alarm"].visible and h["label/status"].text == "running"
    sc.update_once(snap)
    assert h["label/alarm"].visible
    sc.update_once(dict(snap, alarms=[dict(lag, active=False)]))
    assert not h["label/alarm"].visible
    # a long message is cut to a few short lines (the dashboard's banner shows it whole)
    sc.update_once(dict(snap, alarms=[dict(lag, message="x" * 200)]))
    lines = h["label/alarm"].text.split("\n")
    assert len(lines) == view.ALARM_LINES and lines[-1].endswith("…")
    assert all(len(line) <= view.ALARM_LINE_CHARS for line in lines)


def test_exaggeration_slider_rescales_and_relabels(server: viser.ViserServer) -> None:
    snap = demo_snapshot(slide_um=10.0, command_um=10.0)
    sc = viser_scene.SlideScene(server, lambda: snap)
    sc.update_once()
    assert y_of(sc.handles["slide"]) == pytest.approx(10e-6 * K)
    sc.handles["gui/exaggeration"].value = 250.0
    assert sc.update_once() is True
    assert y_of(sc.handles["slide"]) == pytest.approx(10e-6 * 250.0)
    assert "air gap ×250" in sc.handles["label/scale"].text


def test_updates_are_coalesced(server: viser.ViserServer) -> None:
    snap = demo_snapshot(slide_um=20.0)
    sc = viser_scene.SlideScene(server, lambda: snap)
    assert sc.update_once() is True
    assert sc.update_once() is False  # nothing visible changed: no atomic block, no messages
    assert sc.updates_applied == 1
    assert sc.update_once(dict(snap, slide_um=21.0)) is True


def test_thread_idles_without_clients_and_runs_at_its_rate_with_one(server: viser.ViserServer) -> None:
    calls = [0]
    snap = demo_snapshot()

    def state() -> dict[str, Any]:
        calls[0] += 1
        return dict(snap, slide_um=float(calls[0] % 50))  # every state differs: every tick applies

    sc = viser_scene.SlideScene(server, state)
    sc.start()
    try:
        time.sleep(0.4)
        assert calls[0] == 0 and sc.updates_applied == 0  # nobody connected: not even a read
        with ws_client(server.get_port()):
            deadline = time.monotonic() + 5.0
            while not server.get_clients() and time.monotonic() < deadline:
                time.sleep(0.02)
            assert server.get_clients()
            c0, t0 = calls[0], time.monotonic()
            time.sleep(1.0)
            rate = (calls[0] - c0) / (time.monotonic() - t0)
        hz = view.DEFAULT_RATE_HZ
        assert hz / 3 <= rate <= hz * 1.2, rate  # a loaded 2-core machine may lose some ticks
        assert sc.updates_applied >= hz / 3  # every state differed: each read was applied
    finally:
        sc.stop()
    assert sc._thread is None
    n = calls[0]
    time.sleep(0.1)
    assert calls[0] == n  # stopped means stopped


def test_port_is_read_back_when_busy() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = int(busy.getsockname()[1])
        sc = viser_scene.SlideScene(state_fn=lambda: None, host="127.0.0.1", port=port)
        try:
            assert sc.port != port
            assert sc.url == f"http://127.0.0.1:{sc.port}"
            assert sc.update_once() is False  # no state yet
        finally:
            sc.stop()


def test_needs_a_state_fn(server: viser.ViserServer) -> None:
    with pytest.raises(ValueError, match="state_fn"):
        viser_scene.SlideScene(server)


def record_assignments(handle: Any, key: str, log: list[str]) -> None:
    """Log "key.attr" for every later assignment to ``handle`` (a subclass of its own class, so viser's
    classes stay as they are)."""
    cls = type(handle)

    def setattr_logged(self: Any, name: str, value: Any) -> None:
        log.append(f"{key}.{name}")
        cls.__setattr__(self, name, value)

    handle.__class__ = type(cls.__name__, (cls,), {"__setattr__": setattr_logged})


def test_only_what_changed_is_sent_again(server: viser.ViserServer) -> None:
    snap = demo_snapshot(slide_um=20.0, command_um=20.0)
    sc = viser_scene.SlideScene(server, lambda: snap)
    sc.update_once()
    h = sc.handles
    sent: list[str] = []
    for key in ("slide", "ghost", "label/slide", "label/force"):
        record_assignments(h[key], key, sent)
    # 0.004 µm further: the slide moves 4e-7 m in the scene (under SAME_M) and its label still reads +20.0
    assert sc.update_once(dict(snap, slide_um=20.004, force_n=9.0)) is True
    assert sent == ["label/force.text"]
    assert h["label/force"].text.startswith("F 9.00 N")
    assert y_of(h["slide"]) == pytest.approx(20e-6 * K)
    sent.clear()
    sc.update_once(dict(snap, slide_um=25.0, force_n=9.0))  # 5 µm: 0.5 mm in the scene
    assert "slide.position" in sent and "label/slide.text" in sent and "label/force.text" not in sent
    assert y_of(h["slide"]) == pytest.approx(25e-6 * K)


def test_the_y_carriage_carries_the_guide_and_the_surface_is_drawn(server: viser.ViserServer) -> None:
    """A real hybrid run: the carriage, the magnets and the slide move by the axis offset (scaled like the
    slide), the slide by axis + slide; the produced surface and the plan are drawn on the part where the
    simulator's surface memory says."""
    sim = Simulator(load_scenario("hybrid-fig8"))
    for _ in range(2500):  # 0.5 s: the axis has taken over most of the slide's offset
        sim.step()
    snap = sim.snapshot()
    assert snap["axis_um"] > 100.0
    prof = sim.surface_profile()
    surf_um = [None if v != v else v for v in prof["surface_um"].tolist()]
    surface = {
        "x_mm": prof["x_mm"].tolist(),
        "surface_um": surf_um,
        "planned_um": prof["planned_um"].tolist(),
    }
    sc = viser_scene.SlideScene(server, lambda: snap, surface_fn=lambda: surface)
    sc.update_once()
    h = sc.handles
    ax = snap["axis_um"] * 1e-6 * K
    assert y_of(h["carriage"]) == pytest.approx(ax)
    assert y_of(h["slide"]) == pytest.approx((snap["axis_um"] + snap["slide_um"]) * 1e-6 * K)
    centred = view.SLIDE_HALF_WIDTH_M + 700e-6 * K + view.MAGNET_SIZE_M[1] / 2  # the magnets at axis 0
    assert y_of(h["magnet/Y+1"]) == pytest.approx(ax + centred)
    travel_m = snap["travel_um"] * 1e-6 * K
    assert y_of(h["envelope/-y"]) == pytest.approx(ax - view.SLIDE_HALF_WIDTH_M - travel_m)
    # the surface line: one segment per pair of neighbouring cut bins, at r_tool + surface (exaggerated)
    segs = h["surface"].points
    cut = [(x, s) for x, s in zip(surface["x_mm"], surface["surface_um"], strict=True) if s is not None]
    assert len(segs) == len(cut) - 1
    assert float(segs[-1, 1, 1]) == pytest.approx(view.TOOL_RADIUS_M + cut[-1][1] * 1e-6 * K, rel=1e-5)
    assert float(segs[0, 0, 0]) == pytest.approx(cut[0][0] * view.PATH_SCALE_M_PER_MM, rel=1e-5)
    assert len(h["planned"].points) == len(surface["x_mm"]) - 1
