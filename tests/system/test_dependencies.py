"""A plain install (`pip install .`, no extras) has every library that app/ and controller/ import."""

from __future__ import annotations

import ast
import importlib.metadata as md
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[2]
FIRST_PARTY = {"app", "controller", "static", "__future__"}


def installed_by(requirements: list[str]) -> set[str]:
    """Names of the distributions ``requirements`` bring in, their own requirements included (with the
    extras asked for, markers evaluated for this interpreter)."""
    seen: set[tuple[str, frozenset[str]]] = set()
    stack = [Requirement(r) for r in requirements]
    while stack:
        req = stack.pop()
        key = (canonicalize_name(req.name), frozenset(req.extras))
        if key in seen:
            continue
        seen.add(key)
        try:
            sub = md.requires(req.name) or []
        except md.PackageNotFoundError:
            continue
        for r in map(Requirement, sub):
            envs = [{"extra": e} for e in req.extras] or [{"extra": ""}]
            if r.marker is None or any(r.marker.evaluate(env) for env in envs):
                stack.append(r)
    return {name for name, _ in seen}


def imported_modules(*packages: str) -> dict[str, str]:
    """Top-level third-party modules imported anywhere in ``packages`` (also inside functions), each with
    one file that imports it."""
    found: dict[str, str] = {}
    for pkg in packages:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
                names: list[str] = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                for n in names:
                    top = n.split(".")[0]
                    if top not in sys.stdlib_module_names and top not in FIRST_PARTY:
                        found.setdefault(top, str(f.relative_to(ROOT)))
    return found


def top_level_imports(*packages: str) -> set[str]:
    """Third-party modules imported at module level (not inside a function) in ``packages``."""
    found: set[str] = set()
    for pkg in packages:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            for node in ast.parse(f.read_text(encoding="utf-8")).body:
                if isinstance(node, ast.Import):
                    found |= {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    found.add(node.module.split(".")[0])
    return found


def test_every_import_of_the_package_comes_with_a_plain_install():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    available = installed_by(project["dependencies"])
    # an optional feature (an extra other than test) may import its library inside the function only
    features = [r for name, reqs in project["optional-dependencies"].items() if name != "test" for r in reqs]
    optional = installed_by(features)
    providers = md.packages_distributions()
    modules = imported_modules("app", "controller")
    assert {"numpy", "fastapi", "viser"} <= set(modules)  # the scan sees imports at all
    eager = top_level_imports("app", "controller")

    def provided(m: str, by: set[str]) -> bool:
        return any(canonicalize_name(d) in by for d in providers.get(m, []))

    missing = {
        m: where for m, where in modules.items()
        if not provided(m, available) and (m in eager or not provided(m, optional))
    }  # fmt: skip
    assert not missing, f"imported but not brought in by [project].dependencies: {missing}"


def test_the_check_sees_a_missing_dependency():
    # the test above must be able to fail: without httpx, app/client.py's import is unprovided
    available = installed_by(["numpy>=1.26"])
    assert "numpy" in available and "httpx" not in available
    assert "httpx" in imported_modules("app")
