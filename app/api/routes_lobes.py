"""GET /api/lobes: the stability lobes of the present scenario's tool point (docs/physics.md).

The semi-discretisation (seconds of CPU for a few dozen speeds) runs in a worker process, which the
request's thread waits for: in the request's thread it held the interpreter lock the live loop needs and
the loop overran its ticks (dozens of overruns and a lagging_loop alarm per request on a loaded 2-core
machine; with the worker, as many as without the request: benchmarks/bench_physics_views.py). The
worker is a fresh interpreter (``python -c``, the job and the result pickled through its pipes): not a
fork of a process that runs threads, and unlike a multiprocessing worker it does not import the
server's main module again (a script that serves the API without a ``__main__`` guard would run twice).
Starting it costs about a second; the last CACHED results are kept.
"""

from __future__ import annotations

import functools
import math
import os
import pickle
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from fastapi import APIRouter, Query

from app.api.deps import JSONText, LoopDep
from app.api.schemas.lobes import LobesOut
from app.api.schemas.responses import errors, json_body

if TYPE_CHECKING:
    from controller.analysis.lobes import Cut, Lobes
    from controller.plant.structure import ModalStructure

RPM_RANGE = (100.0, 100000.0)
POINTS_RANGE = (2, 101)
STEPS_RANGE = (4, 80)
CACHED = 8  # lobes kept: of the last structures, cuts and grids asked for
NO_STRUCTURE = ("the present scenario has no [machine.structure] (the tool point's modes); put a scenario "
                "that has one (field: scenario)")  # fmt: skip

router = APIRouter(prefix="/api", tags=["physics"])


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _refuse(field: str, message: str, allowed: str, value: Any) -> JSONText:
    return JSONText({"detail": [{"field": field, "message": message, "allowed": allowed,
                                 "loc": ["query", field], "type": "value_error", "input": value}]},
                    status_code=422)  # fmt: skip


WORKER = ("import pickle, sys\n"
          "from controller.analysis.lobes import lobes\n"
          "args, kwargs = pickle.load(sys.stdin.buffer)\n"
          "pickle.dump(lobes(*args, **kwargs), sys.stdout.buffer)\n")  # fmt: skip


def in_worker(*args: Any, **kwargs: Any) -> Lobes:
    """controller.analysis.lobes.lobes(*args, **kwargs) in a fresh interpreter that finds the same
    ``controller`` package; a worker that fails raises RuntimeError with the end of its stderr."""
    import controller

    root = str(Path(controller.__file__).resolve().parents[1])
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep),
    }
    # -P: the working directory does not shadow the package PYTHONPATH names
    done = subprocess.run([sys.executable, "-P", "-c", WORKER], input=pickle.dumps((args, kwargs)),
                          capture_output=True, env=env, check=False)  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"the lobes' worker failed: {done.stderr.decode(errors='replace')[-2000:]}")
    out: Lobes = pickle.loads(done.stdout)
    return out


@functools.lru_cache(maxsize=CACHED)
def computed(
    structure: ModalStructure, cut: Cut, rpm: tuple[float, ...], ap_max_mm: float, steps: int
) -> Lobes:
    """The lobes of one structure, cut and grid, computed once in a worker process (a page that asks
    again after a reset, a second tab: seconds of CPU each time otherwise)."""
    return in_worker(structure, cut, rpm, ap_max_mm=ap_max_mm, steps=steps)


@router.get("/lobes", response_class=JSONText, summary="Stability lobes of the scenario's tool point",
            responses={**json_body(LobesOut), **errors(409, conflict=NO_STRUCTURE)})  # fmt: skip
def get_lobes(
    loop: LoopDep,
    rpm_min: Annotated[
        float, Query(ge=RPM_RANGE[0], le=RPM_RANGE[1], description="lowest spindle speed (1/min)")
    ] = 5000.0,
    rpm_max: Annotated[
        float, Query(ge=RPM_RANGE[0], le=RPM_RANGE[1], description="highest spindle speed (1/min), > rpm_min")
    ] = 25000.0,
    points: Annotated[
        int, Query(ge=POINTS_RANGE[0], le=POINTS_RANGE[1], description="number of speeds, evenly spaced")
    ] = 41,
    ae_mm: Annotated[
        float | None,
        Query(
            gt=0.0,
            le=1000.0,
            description="width of cut (mm); default the scenario's operating.ae0_mm; ≥ the diameter: a slot",
        ),
    ] = None,
    ap_max_mm: Annotated[
        float, Query(gt=0.0, le=100.0, description="largest axial depth searched (mm)")
    ] = 10.0,
    steps: Annotated[
        int,
        Query(ge=STEPS_RANGE[0], le=STEPS_RANGE[1], description="semi-discretisation steps per tooth period"),
    ] = 40,
) -> JSONText:
    """The limiting axial depth a_lim over spindle speed by the zero-order solution and
    semi-discretisation, for the modes of the present scenario's ``[machine.structure]`` and its cutter
    (``[machine.cutting]``); the width of cut ``ae_mm`` or the scenario's. 422 when ``rpm_max`` is not
    above ``rpm_min``; 409 when the scenario has no structure."""
    from controller.analysis.lobes import cut_of

    if not rpm_max > rpm_min:
        return _refuse("rpm_max", f"rpm_max must be above rpm_min = {rpm_min:g}", f"> {rpm_min:g}", rpm_max)
    sc = loop.scenario
    if sc.structure is None:
        return JSONText({"detail": [{"field": "scenario", "message": NO_STRUCTURE, "type": "conflict"}]},
                        status_code=409)  # fmt: skip
    cut = cut_of(sc.machine.cutting, ae_mm if ae_mm is not None else sc.operating.ae0_mm)
    r = computed(sc.structure, cut, tuple(np.linspace(rpm_min, rpm_max, points).tolist()), ap_max_mm, steps)
    return JSONText({"scenario": sc.name, "teeth": cut.teeth, "up_milling": cut.up_milling,
                     "radial_immersion": cut.radial_immersion, "ap_max_mm": ap_max_mm,
                     "rpm": r.rpm.tolist(), "zoa_mm": [_num(v) for v in r.zoa_mm],
                     "sd_mm": [_num(v) for v in r.sd_mm], "sd_kind": list(r.sd_kind)})  # fmt: skip
