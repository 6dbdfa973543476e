"""Without the optional extras the base service still works, and every flag that needs one says which
extra to install. The extras are made absent in a fresh interpreter by a meta-path finder that refuses
their modules, as if they had never been installed."""

from __future__ import annotations

import importlib.metadata as md
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.utils import canonicalize_name
from system.test_dependencies import installed_by

from app.integrations.extras import EXTRAS

ROOT = Path(__file__).resolve().parents[2]

PROBE = r"""
import contextlib, io, json, sys
BLOCKED = {"asyncua", "prometheus_client", "distributed", "dask", "pyarrow", "pandas", "plyfile"}

class Absent:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, Absent())
out = {}

from app.cli.main import main
from app.live.loop import LiveLoop
from app.main import create_app
from fastapi.testclient import TestClient

loop = LiveLoop("demo", running=False, ring_capacity=1000)
with TestClient(create_app(loop)) as c:  # the base service, without any extra
    out["state"] = c.get("/api/state").status_code

def run(argv):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return {"code": code, "err": err.getvalue()}

import controller
from app.runs.writer import record_result
runs = sys.argv[1]
rid = record_result(controller.simulate("paper-fig7", duration_s=0.01), runs)
out["opcua"] = run(["serve", "--opcua", "--no-scene"])
out["metrics"] = run(["serve", "--metrics", "--no-scene"])
out["cluster"] = run(["sweep", "paper-fig7", "--grid", "xi=0.7", "--scheduler", "tcp://127.0.0.1:1"])
out["parquet"] = run(["runs", "export", rid, "--runs-dir", runs, "--format", "parquet"])
scans = __import__("pathlib").Path(controller.__file__).parent / "scenarios" / "scans"
out["nc"] = run(["nc", "export", "recontour", "-o", runs + "/r.nc"])
plan = ["plan", runs + "/r.nc", "--scenario", "recontour", "--scan"]
out["ply"] = run([*plan, str(scans / "recontour-buildup.ply")])
out["csv-scan"] = run([*plan, str(scans / "recontour-buildup.csv")])
out["csv"] = run(["runs", "export", rid, "--runs-dir", runs, "--format", "csv", "--out", runs + "/x.csv"])
try:
    import app.integrations.opcua_server  # noqa: F401
except ImportError as exc:
    out["import"] = f"{type(exc).__name__}: {exc}"
print(json.dumps(out))
"""


def test_without_the_extras_the_base_works_and_each_flag_names_its_extra(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path / "runs")], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["state"] == 200
    for extra, flag in (("opcua", "--opcua"), ("metrics", "--metrics"), ("cluster", "--scheduler"),
                        ("parquet", "--format parquet"), ("ply", "--scan")):  # fmt: skip
        res = out[extra]
        assert res["code"] == 2, (extra, res)
        lines = res["err"].strip().splitlines()
        assert len(lines) == 1, res["err"]  # one line, no traceback
        assert flag in lines[0] and f"pip install 'millforce[{extra}]'" in lines[0], lines[0]
    assert out["csv"]["code"] == 0 and (tmp_path / "runs" / "x.csv").is_file()  # CSV needs no extra
    assert out["nc"]["code"] == 0 and out["csv-scan"]["code"] == 0  # nor does a scan CSV
    assert out["import"].startswith("MissingExtraError: --opcua needs the optional extra 'opcua'")


def test_each_extra_brings_the_modules_its_integration_imports() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    providers = md.packages_distributions()
    for extra, modules in EXTRAS.items():
        available = installed_by(project["optional-dependencies"][extra])
        for m in modules:
            assert any(canonicalize_name(d) in available for d in providers.get(m, [])), (extra, m)
    assert set(project["optional-dependencies"]) >= {*EXTRAS, "test"}
    assert f"millforce[{','.join(EXTRAS)}]" in project["optional-dependencies"]["test"]
