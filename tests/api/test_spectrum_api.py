"""GET /api/spectrum on a real server on loopback: the body against the schema the OpenAPI document
publishes (JSON Schema and the pydantic model), the harmonics' amplitudes against a direct projection of
the same samples read from /api/telemetry (a rectangular DFT over the whole revolutions: for a periodic
force both give the Fourier coefficients exactly), runout's once-per-revolution component in the raw
channels and not in the revolution mean, the window after a speed change, the not-ready body, the 422s
naming the parameter, and the operation's contract."""

from __future__ import annotations

import math
from typing import Any

import httpx
import jsonschema_rs
import numpy as np
import pytest

from app.api.schemas.responses import ErrorBody
from app.api.schemas.spectrum import SpectrumOut
from controller import scenario_from_dict

RUNOUT = {"name": "runout-quiet", "endless": True, "mode": "off",
          "machine": {"cutting": {"runout_um": 5.0, "runout_phase_deg": 20.0},
                      "dynamometer": {"noise_n": 0.0}},
          "operating": {"ae0_mm": 0.2, "x_start_mm": 80.0}, "workpiece": {"ap_mm": 2.0}}  # fmt: skip


def validator(base: str) -> jsonschema_rs.Validator:
    doc = httpx.get(f"{base}/openapi.json").json()
    body = doc["paths"]["/api/spectrum"]["get"]["responses"]["200"]["content"]["application/json"]["schema"]
    return jsonschema_rs.validator_for({**body, "components": doc["components"]})


def spectrum(base: str, check: jsonschema_rs.Validator, **params: Any) -> dict[str, Any]:
    r = httpx.get(f"{base}/api/spectrum", params=params, timeout=30)
    assert r.status_code == 200, r.text[:300]
    body = r.json()
    assert not [e.message for e in check.iter_errors(body)]
    SpectrumOut.model_validate(body)
    return body


def projected(x: np.ndarray, k: np.ndarray, samples_per_rev: float) -> np.ndarray:
    """2|Σ x_n e^{−2πi k n/spr}|/N: the amplitude of harmonic k over whole revolutions (half that at the
    Nyquist frequency, k = spr/2, where the component is its own mirror image)."""
    n = np.arange(len(x))
    own = np.where(2 * k == samples_per_rev, 1.0, 2.0)
    return own * np.abs(np.exp(-2j * math.pi * np.outer(k, n) / samples_per_rev) @ x) / len(x)


def test_runout_is_in_the_force_and_not_in_the_revolution_mean(make_live_server: Any) -> None:
    srv = make_live_server(scenario_from_dict(RUNOUT), running=False)
    base = srv.url
    check = validator(base)
    srv.loop.run("step", 6000)
    body = spectrum(base, check)
    assert body["ready"] and body["samples"] == 5000 and body["revolutions"] == 100
    assert (body["spindle_rpm"], body["spindle_hz"], body["tooth_hz"]) == (6000.0, 100.0, 200.0)
    assert body["harmonics_hz"] == pytest.approx([100.0 * k for k in range(1, 26)])
    assert body["resolution_hz"] == pytest.approx(1.0) and body["bins"] == body["points"] == 2501
    assert body["freq_hz"] == [float(k) for k in range(2501)]
    assert body["noise_floor_n"] == 0.0 and body["aliases"] == []
    tel = httpx.get(
        f"{base}/api/telemetry", params={"fields": "t_s,ff_n,ffn_n,force_n", "since": 1000}
    ).json()
    assert tel["t_s"][0] == pytest.approx(body["t_from_s"]) and tel["t_s"][-1] == pytest.approx(
        body["t_to_s"]
    )
    k = np.arange(1, 26)
    for f in ("ff_n", "ffn_n", "force_n"):
        got = np.array(body["channels"][f]["harmonics_n"])
        want = projected(np.array(tel[f]) - np.mean(tel[f]), k, 50.0)
        np.testing.assert_allclose(got, want, atol=1e-9)
        assert body["channels"][f]["mean_n"] == pytest.approx(np.mean(tel[f]), rel=1e-12)
        amp = body["channels"][f]["amplitude_n"]
        # the long lists to 6 significant digits
        assert amp[100] == float(f"{got[0]:.6g}") and amp[0] == float(f"{abs(np.mean(tel[f])):.6g}")
    assert body["channels"]["ff_n"]["harmonics_n"][0] > 5.0  # 2|c1| sinc(1/50): 5.37 N
    assert body["channels"]["force_n"]["harmonics_n"][0] < 1e-9
    # fewer points: each group's peak, at the group's middle frequency
    few = spectrum(base, check, fields="force_n,ff_n", max_points=500)
    assert set(few["channels"]) == {"force_n", "ff_n"} and few["points"] == len(few["freq_hz"]) <= 500
    assert max(few["channels"]["ff_n"]["amplitude_n"]) == max(body["channels"]["ff_n"]["amplitude_n"])


def test_the_window_after_a_speed_change_and_before_two_revolutions(make_live_server: Any) -> None:
    srv = make_live_server("spindle-change", running=False)
    base = srv.url
    check = validator(base)
    srv.loop.run("step", 60)
    none = spectrum(base, check)
    assert not none["ready"] and "fewer than 2 revolutions" in none["reason"]
    assert none["samples"] == 0 and none["freq_hz"] == [] and none["channels"] == {}
    srv.loop.run("step", 4000 - 60)  # 0.8 s: 6000 rpm until 0.5 s, 8000 rpm since
    body = spectrum(base, check, seconds=2)
    assert body["spindle_rpm"] == 8000.0 and body["tooth_hz"] == pytest.approx(8000 / 30)
    assert body["samples"] % 75 == 0 and body["revolutions"] == body["samples"] * 2 // 75
    assert body["t_from_s"] >= 0.5 + 60 / 8000 - 1e-9  # one revolution after the change
    assert body["samples"] == 1500 - 75  # 0.3 s at 8000 rpm less the first revolution: 1425 samples
    assert body["aliases"][0]["order"] == 10 and body["aliases"][0]["freq_hz"] == pytest.approx(
        5000 - 8000 / 3
    )


@pytest.mark.parametrize(("params", "field"), [
    ({"seconds": 0}, "seconds"), ({"seconds": 10.5}, "seconds"), ({"seconds": "nan"}, "seconds"),
    ({"max_points": 15}, "max_points"), ({"max_points": 25002}, "max_points"),
    ({"fields": "ff_n,nope"}, "fields"), ({"fields": "ff_n,ff_n"}, "fields"), ({"fields": "t_s"}, "fields"),
])  # fmt: skip
def test_bad_parameters_are_422_naming_them(
    make_live_server: Any, params: dict[str, Any], field: str
) -> None:
    srv = make_live_server("demo", running=False)
    r = httpx.get(f"{srv.url}/api/spectrum", params=params)
    assert r.status_code == 422
    err = ErrorBody.model_validate(r.json()).detail[0]
    assert err.field == field and err.allowed


def test_the_operation_is_in_the_openapi_document(make_live_server: Any) -> None:
    srv = make_live_server("demo", running=False)
    op = httpx.get(f"{srv.url}/openapi.json").json()["paths"]["/api/spectrum"]["get"]
    assert {"200", "422"} <= set(op["responses"]) and "x-fields" not in op
    params = {p["name"]: p for p in op["parameters"]}
    assert params["seconds"]["schema"]["minimum"] == 0.01 and params["seconds"]["schema"]["maximum"] == 10
    assert (
        params["max_points"]["schema"] | {"type": "integer", "minimum": 16, "maximum": 25001}
        == (params["max_points"]["schema"])
    )
    assert params["fields"]["schema"]["items"]["enum"] == ["ff_n", "ffn_n", "force_n"]
    assert params["fields"]["explode"] is False
    assert all(p["description"].endswith(")") or p["name"] == "fields" for p in op["parameters"])
    ref = op["responses"]["200"]["content"]["application/json"]["schema"]["$ref"]
    props = httpx.get(f"{srv.url}/openapi.json").json()["components"]["schemas"][ref.split("/")[-1]][
        "properties"
    ]
    unitless = {"ready", "reason", "fields", "window", "channels", "aliases"}
    assert all(v["description"].endswith(")") for k, v in props.items() if k not in unitless), props
