"""Plugin controllers in the paced live loop: a step far too slow shows as the loop's overrun with the plugin
named and the loop keeps running (and answers commands); a faulty one is the simulator's alarm, never
the loop's fault state."""

from __future__ import annotations

from conftest import wait_for


def test_a_slow_plugin_is_an_overrun_with_its_name_and_the_loop_goes_on(plugins, make_loop) -> None:
    name = plugins.load("faulty_plugins:Sleeps")  # 50 ms per 200 µs sample
    # at 0.1× a tick owes 5 samples: 250 ms of sleeping, 25 ticks late
    loop = make_loop("demo", mode=name, speed=0.1, running=True)
    assert wait_for(lambda: loop.overruns >= 1, timeout=10.0)
    h = loop.health()
    assert h["last_overruns"][-1]["controller"] == name and h["last_overruns"][-1]["late_ms"] > 10.0
    assert loop.run_state == "running" and not loop.alarms()
    k0 = loop.sim.k
    st = loop.set_mode("fixed")  # applied between ticks: the loop still takes commands
    assert st["mode"] == "fixed" and st["run"] == "running"
    assert wait_for(lambda: loop.sim.k > k0 + 50, timeout=10.0)  # and runs on, now in real time


def test_a_faulty_plugin_is_the_machines_alarm_not_a_loop_fault(plugins, make_loop) -> None:
    name = plugins.load("faulty_plugins:ReturnsNan")
    loop = make_loop("demo", mode=name, speed=None, running=True)
    assert wait_for(lambda: loop.state()["mode"] == "off", timeout=10.0)
    st = loop.state()
    assert st["run"] == "running" and not loop.alarms()  # the loop's own alarms: none
    (alarm,) = [a for a in st["alarms"] if a["kind"] == "controller_fault"]
    assert "returns-nan: step returned nan" in alarm["message"]
    kinds = [e["kind"] for e in loop.events()]
    assert "controller_fault" in kinds and "alarm" in kinds
    k0 = loop.sim.k
    assert wait_for(lambda: loop.sim.k > k0 + 1000, timeout=10.0)
