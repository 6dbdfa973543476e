"""The numerical core imports nothing of the shell."""

from __future__ import annotations

import subprocess
import sys


def test_controller_imports_no_app_web_viser_or_plotting():
    # matplotlib only once a result is plotted (SimulationResult.plot imports it)
    code = (
        "import sys, controller; r = controller.simulate('paper-fig7', duration_s=0.01); r.metrics();"
        "bad = sorted({m.split('.')[0] for m in sys.modules} & {'app', 'fastapi', 'uvicorn', 'viser',"
        " 'starlette', 'threading_extra', 'matplotlib', 'pandas'}); print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_the_check_sees_matplotlib_once_a_result_is_plotted():
    code = (
        "import sys, controller; controller.simulate('paper-fig7', duration_s=0.01).plot();"
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"
