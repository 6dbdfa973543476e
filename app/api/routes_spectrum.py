"""GET /api/spectrum: amplitude spectra of the newest force samples with the spindle's harmonics
(app/live/spectrum.py picks the samples; controller/analysis/spectrum.py transforms them). Computed on
request in the request's worker thread, from a copy of the ring's rows: the loop is not waited for."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import Response

from app.api.deps import JSONText, LoopDep, dumps
from app.api.schemas.responses import json_body
from app.api.schemas.spectrum import SpectrumOut
from app.live import spectrum as window
from app.live.background import Yielder
from controller.control.tuning import TuningError

router = APIRouter(prefix="/api", tags=["physics"])
FIELDS_ALLOWED = f"comma-separated names from: {', '.join(window.CHANNELS)}"
# the long lists are formatted a chunk at a time, pausing for the loop thread (app.live.background): a
# thousand amplitudes take milliseconds of the interpreter (tens on a loaded 2-core machine), which the
# paced loop would otherwise wait through; to 6 significant digits (finite numbers: valid JSON), half the
# text and the time of the shortest exact form
CHUNK = 256
DIGITS = "{:.6g}".format


def _floats(values: list[float], pause: Callable[[], None]) -> str:
    parts = []
    for i in range(0, len(values), CHUNK):
        parts.append(",".join(map(DIGITS, values[i : i + CHUNK])))
        pause()
    return "[" + ",".join(parts) + "]"


def encode(body: dict[str, Any]) -> str:
    """The body as JSON: its long lists (freq_hz, each channel's amplitude_n) to 6 significant digits, a
    chunk at a time; every other number in the shortest form that reads back the same."""
    pause = Yielder()
    chans = ",".join(
        f'{dumps(name)}:{{"amplitude_n":{_floats(c["amplitude_n"], pause)},"mean_n":{dumps(c["mean_n"])},'
        f'"harmonics_n":{dumps(c["harmonics_n"])}}}'
        for name, c in body["channels"].items()
    )
    rest = dumps({k: v for k, v in body.items() if k not in ("freq_hz", "channels")})
    return f'{rest[:-1]},"freq_hz":{_floats(body["freq_hz"], pause)},"channels":{{{chans}}}}}'


def parse_channels(fields: list[str] | None) -> tuple[str, ...]:
    """Comma-separated (or repeated) names from :data:`app.live.spectrum.CHANNELS`, each once (None or
    empty: all of them); anything else raises TuningError on 'fields' (a 422)."""
    text = ",".join(fields or ())
    if not text:
        return window.CHANNELS
    names = tuple(text.split(","))
    if any(n not in window.CHANNELS for n in names) or len(set(names)) != len(names):
        raise TuningError("fields", text, FIELDS_ALLOWED + ", each once")
    return names


@router.get("/spectrum", response_class=JSONText, summary="Force spectrum of the newest samples",
            responses=json_body(SpectrumOut), openapi_extra={"x-fields": list(window.CHANNELS)})  # fmt: skip
def get_spectrum(
    loop: LoopDep,
    seconds: Annotated[
        float,
        Query(
            ge=window.SECONDS_RANGE[0],
            le=window.SECONDS_RANGE[1],
            allow_inf_nan=False,
            description="the longest window, back from the newest sample (s)",
        ),
    ] = window.DEFAULT_SECONDS,
    fields: Annotated[
        list[str] | None,
        Query(description=f"the channels transformed, {FIELDS_ALLOWED} (default: all)"),
    ] = None,
    max_points: Annotated[
        int,
        Query(
            ge=window.MAX_POINTS_RANGE[0],
            le=window.MAX_POINTS_RANGE[1],
            description="the most points sent per channel; more bins are sent as each group's peak (points)",
        ),
    ] = window.DEFAULT_MAX_POINTS,
) -> Response:
    """The Hann-windowed amplitude spectrum (N over Hz; a sinusoid of amplitude A shows as A) of the
    dynamometer's feed and feed-normal force (``ff_n``, ``ffn_n``) and of the controlled revolution mean
    (``force_n``) over the newest whole revolutions of the present run at its present spindle speed, at
    most ``seconds``; the spindle and tooth-passing harmonics and where the tooth harmonics above the
    Nyquist frequency fold to. ``ready`` false (still 200) while fewer than two revolutions are there."""
    names = parse_channels(fields)
    sc = loop.scenario
    ts_s = sc.machine.ts_s
    n = round(seconds / ts_s)
    since = max(0, loop.ring.written - n)
    _, cols = loop.ring.read(since, fields=(*window.COLUMNS, *names))
    body = window.spectrum_body(cols, names, ts_s=ts_s, teeth=sc.machine.cutting.teeth,
                                noise_n=sc.machine.dynamometer.noise_n, seconds=seconds,
                                max_points=max_points)  # fmt: skip
    if loop.scenario is not sc:  # switched while reading: the marks may be the former scenario's
        body = window.spectrum_body({c: cols[c][:0] for c in cols}, names, ts_s=ts_s, teeth=1, noise_n=0.0,
                                    seconds=seconds, max_points=max_points)  # fmt: skip
        body["reason"] = "the scenario changed while the samples were read: ask again"
    return Response(encode(body), media_type="application/json")
