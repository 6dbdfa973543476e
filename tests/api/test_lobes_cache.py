"""GET /api/lobes computes the lobes of one structure, cut and speed grid once, in a worker interpreter:
asked again (a page after a reset, a second tab) it answers from the cache, the same body; the worker
computes what the core does and says why it failed."""

from __future__ import annotations

from typing import Any

import httpx
import pytest
from test_lobes_api import BENCH

from app.api import routes_lobes


def test_the_same_lobes_are_computed_once(make_live_server: Any) -> None:
    srv = make_live_server("demo", running=False)
    assert httpx.put(f"{srv.url}/api/scenario", json={"scenario": BENCH}).status_code == 200
    routes_lobes.computed.cache_clear()
    q = {"rpm_min": 17000, "rpm_max": 18000, "points": 3, "steps": 10}
    first = httpx.get(f"{srv.url}/api/lobes", params=q, timeout=60).json()
    again = httpx.get(f"{srv.url}/api/lobes", params=q, timeout=60).json()
    info = routes_lobes.computed.cache_info()
    assert (info.misses, info.hits) == (1, 1) and first == again
    httpx.get(f"{srv.url}/api/lobes", params={**q, "points": 2}, timeout=60)
    assert routes_lobes.computed.cache_info().misses == 2


def test_the_worker_computes_what_the_core_does_and_says_why_it_failed() -> None:
    from controller.analysis.lobes import Cut, lobes
    from controller.plant.structure import ModalStructure, Mode

    structure = ModalStructure(x=(Mode.from_mass(922.0, 0.011, 0.03993),))
    cut = Cut(2, 6e8, 2e8, 0.05, False)
    got = routes_lobes.in_worker(structure, cut, (9000.0, 17500.0), steps=10)
    want = lobes(structure, cut, (9000.0, 17500.0), steps=10)
    assert list(got.sd_mm) == list(want.sd_mm) and got.sd_kind == want.sd_kind
    with pytest.raises(RuntimeError, match="rpm must be one or more finite speeds"):
        routes_lobes.in_worker(structure, cut, ())
