"""The hook of ``millforce serve`` (app/integrations/cli.py, used by app/cli/serve.py): the flags give the
metrics router, the WebSocket count and the OPC UA service, mounted in front of the dashboard's static
files."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

pytest.importorskip("prometheus_client")
pytest.importorskip("asyncua")

from fastapi.testclient import TestClient

from app.cli.main import build_parser
from app.integrations.cli import serve_extras
from app.live.loop import LiveLoop
from app.main import create_app


def listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_serve_flags_add_metrics_and_opc_ua(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # the runs router's default directory
    args = build_parser().parse_args(["serve", "--no-scene", "--metrics", "--opcua", "0"])
    assert (args.metrics, args.opcua, args.opcua_host) == (True, 0, "127.0.0.1")
    loop = LiveLoop("demo", running=False, ring_capacity=1000)
    extras = serve_extras(loop, args)  # starts the OPC UA server before the loop
    (line,) = [u for u in extras.urls if u.startswith("OPC UA")]
    port = int(line.rsplit(":", 1)[1].split("/")[0])
    assert port != 0 and not loop.alive
    assert listening(port)
    assert any("/metrics" in u for u in extras.urls)
    app = create_app(loop, scene=False, extra_routers=extras.routers, services=extras.services,
                     manage_loop=False)  # fmt: skip
    assert extras.install(app) is app and set(extras.urls) <= set(app.state.urls)  # the console lines
    with TestClient(app) as c:
        r = c.get("/metrics")
        assert r.status_code == 200 and "millforce_force_newtons" in r.text  # not the static files' 404
        with c.websocket_connect("/ws/telemetry?hz=5") as ws:
            ws.receive_text()
            assert "millforce_websocket_clients 1.0" in c.get("/metrics").text
    assert not listening(port)  # stopped with the app
    plain = build_parser().parse_args(["serve", "--no-scene"])
    assert (plain.metrics, plain.opcua) == (False, None)
    assert serve_extras(loop, plain) == type(extras)()  # no flag: nothing added


def test_opc_ua_flags_are_checked_before_anything_starts(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from app.cli.main import main

    monkeypatch.delenv("MILLFORCE_TOKEN", raising=False)
    assert main(["serve", "--no-scene", "--opcua", "0", "--opcua-cert", "cert.der"]) == 2
    assert "--opcua-cert and --opcua-key go together" in capsys.readouterr().err
    assert main(["serve", "--no-scene", "--opcua", "0", "--opcua-cert", "x.der", "--opcua-key", "x.pem"]) == 2
    assert "--opcua-cert: no such file: x.der" in capsys.readouterr().err
    assert main(["serve", "--no-scene", "--opcua", "0", "--opcua-hz", "60"]) == 2
    assert "--opcua-hz: must lie in [1, 30]" in capsys.readouterr().err
    assert main(["serve", "--no-scene", "--opcua", "0", "--opcua-host", "127.0.0.2"]) == 2
    assert "--opcua-host: refusing to listen on 127.0.0.2 without an access token" in capsys.readouterr().err
