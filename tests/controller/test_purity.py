"""The numerical core imports nothing of the shell."""

from __future__ import annotations

import subprocess
import sys


def test_controller_imports_no_app_web_or_viser():
    code = (
        "import sys, controller; controller.simulate('paper-fig7', duration_s=0.01);"
        "bad = sorted({m.split('.')[0] for m in sys.modules} & {'app', 'fastapi', 'uvicorn', 'viser',"
        " 'starlette', 'threading_extra'}); print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
