"""The dashboard's files (static/) without a browser: ES modules whose imports all resolve, no copy of the
server's sample time, every file shipped as package data; and the server side of what the page reads at
start (GET /api/channels, ``ts_s`` in the state). tests/test_dashboard.py runs the page itself."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from fastapi.testclient import TestClient

ROOT = Path(__file__).resolve().parents[2]
STATIC = ROOT / "static"
IMPORT = re.compile(r"""^\s*import\s+(?:[\w$*{}\s,]+\s+from\s+)?['"]([^'"]+)['"]""", re.M)
# the controller's sample time, however written: 0.0002 / .0002 s, 2e-4, 200e-6, 0.2 ms, 5 kHz, 5e3 Hz
SAMPLE_TIME = re.compile(r"(?<![\d.])0?\.0002(?!\d)|\b2(?:\.0*)?e-4\b|\b200(?:\.0*)?e-6\b|\b0\.2\s*ms\b"
                         r"|\b5\s*kHz\b|\b5(?:\.0*)?e3\b", re.I)  # fmt: skip


def text_files() -> list[Path]:
    return [p for p in STATIC.rglob("*") if p.is_file() and p.suffix in {".js", ".html", ".css"}]


def module_entry() -> Path:
    html = (STATIC / "index.html").read_text()
    srcs = re.findall(r'<script\s+type="module"\s+src="([^"]+)"', html)
    assert len(srcs) == 1, srcs
    assert "app.js" not in html
    return STATIC / srcs[0]


def test_the_sample_time_pattern_finds_what_it_must() -> None:
    written_out = ("const TS = 0.0002;", "ts = .0002", "2e-4", "200e-6", "1 step = 0.2 ms", "at 5 kHz", "5e3")
    for written in written_out:
        assert SAMPLE_TIME.search(written), written
    for innocent in ("limit=5000", "0.00025", "10.0002", "0.25 ms", "12e-45", "Math.min(5000, b * 2)"):
        assert not SAMPLE_TIME.search(innocent), innocent


def test_no_sample_time_is_written_into_the_dashboard() -> None:
    hits = [
        f"{p.relative_to(ROOT)}:{n}: {line.strip()}"
        for p in text_files()
        for n, line in enumerate(p.read_text().splitlines(), 1)
        if SAMPLE_TIME.search(line)
    ]
    assert hits == [], "\n".join(hits)


def test_every_module_is_reached_from_the_entry_and_every_import_resolves() -> None:
    entry = module_entry()
    seen: set[Path] = set()
    todo = [entry]
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        text = mod.read_text()
        assert text.startswith("/* "), f"{mod.name}: no header comment saying what the module is for"
        for spec in IMPORT.findall(text):
            assert spec.startswith("./") and spec.endswith(".js"), f"{mod.name} imports {spec!r}"
            target = (mod.parent / spec).resolve()
            assert target.is_file(), f"{mod.name} imports {spec}, which is not there"
            todo.append(target)
    modules = set((STATIC / "js").glob("*.js"))
    assert len(modules) >= 9
    assert seen == modules, sorted(p.name for p in modules ^ seen)


def test_package_data_ships_every_dashboard_file() -> None:
    """Each file under static/ belongs to the deepest listed package holding it, and one of that package's
    package-data patterns matches it (setuptools expands them with glob in the package's directory)."""
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = {ROOT.joinpath(*name.split(".")): name for name in conf["packages"]}
    missing = []
    for path in STATIC.rglob("*"):
        if not path.is_file() or "__pycache__" in path.parts or path.name == "__init__.py":
            continue
        owner = max((d for d in packages if path.is_relative_to(d)), key=lambda d: len(d.parts), default=None)
        assert owner is not None and owner.is_relative_to(STATIC), f"{path}: in no listed package"
        if path.parent != owner:  # setuptools ships a sub-folder only as a deprecated fallback
            missing.append(f"{path.relative_to(ROOT)}: its folder is not in [tool.setuptools] packages")
        elif not any(path in set(owner.glob(p)) for p in conf["package-data"].get(packages[owner], [])):
            missing.append(f"{path.relative_to(ROOT)}: no package-data pattern of {packages[owner]}")
    assert missing == [], "\n".join(missing)


def test_channels_list_the_telemetry_fields_and_the_sample_time(client: TestClient) -> None:
    r = client.get("/api/channels")
    assert r.status_code == 200
    body = r.json()
    st = client.get("/api/state").json()
    ts_s = client.loop.scenario.machine.ts_s  # type: ignore[attr-defined]
    assert body["ts_s"] == st["ts_s"] == ts_s
    # one channel per field of /api/telemetry, in its order
    tel = client.get("/api/telemetry?limit=1").json()
    fields = [k for k in tel if k not in {"seq", "oldest_seq", "newest_seq", "more"}]
    assert [c["name"] for c in body["channels"]] == fields
    for c in body["channels"]:
        assert set(c) == {"name", "unit", "dtype", "no_value", "label"}, c
        assert c["dtype"] in {"float", "int", "bool"} and c["label"], c
        assert c["no_value"] is None or isinstance(c["no_value"], int | float), c
    units = {c["name"]: c["unit"] for c in body["channels"]}
    assert (units["t_s"], units["force_n"], units["slide_um"], units["x_mm"]) == ("s", "N", "µm", "mm")
    # the state's clock is its step count times ts_s
    client.post("/api/run", json={"action": "step", "steps": 37})
    st = client.get("/api/state").json()
    assert st["k"] >= 37 and st["t_s"] == st["k"] * st["ts_s"]
