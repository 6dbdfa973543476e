"""Write the scans of `recontour`'s part: controller/scenarios/scans/recontour-buildup.csv (a profile) and
recontour-buildup.ply (a point cloud of the same stock).

The stock is the scenario's own nominal profile (its weld build-up: +40 µm over 82.8-83.4 mm, +70 µm over
87.2-88.6 mm, linear flanks) plus what a real part adds, so that it differs from the nominal:

- a smooth bump the drawing does not know: +12 µm Gaussian, centre 85.0 mm (block 30), σ 0.35 mm;
- the build-up measured 5 µm higher than drawn where it is at full height (a weld is never flat-topped
  to the drawing);
- an axial depth that tilts from 2.000 mm at 78 mm to 2.030 mm at 94 mm (the part sits 30 µm skew).

The profile samples it every 50 µm from 78 to 94 mm with probe noise: 1.5 µm rms on the offset, 2 µm rms
on the depth, Gaussian, seed 20251222.

The point cloud is what a line scanner looking at the flank sees (the frame of
controller/plant/point_cloud.py: x along the path, y the stock beyond the nominal surface, z above the
floor of the pass; mm): a scan line every 50 µm from 78.01 to 93.96 mm, on each the points every 50 µm
in z (at a phase of its own) from 0.2 mm below the floor up to the stock's top, 1.5 µm rms of noise on y
and 2 µm on z; and what a scanner also returns: 0.3 % of the points as stray returns 0.1-0.5 mm off the
flank in y, and 40 spatter points 0.3-1 mm above the top. Binary little-endian float32, seed 20251223.

    python scripts/make_recontour_scan.py [--out controller/scenarios/scans/recontour-buildup.csv]
                                          [--ply controller/scenarios/scans/recontour-buildup.ply]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import plyfile

from controller import load_scenario

SCANS = Path(__file__).resolve().parents[1] / "controller" / "scenarios" / "scans"
OUT = SCANS / "recontour-buildup.csv"
PLY = SCANS / "recontour-buildup.ply"
SEED, CLOUD_SEED = 20251222, 20251223
X_FROM_MM, X_TO_MM, STEP_MM = 78.0, 94.0, 0.05
BUMP_UM, BUMP_AT_MM, BUMP_SIGMA_MM = 12.0, 85.0, 0.35
WELD_EXTRA_UM = 5.0
AP_TILT_MM = 0.030
NOISE_OFFSET_UM, NOISE_AP_UM = 1.5, 2.0
LINE_FROM_MM, LINE_PITCH_MM, Z_PITCH_MM, Z_BELOW_MM = 78.01, 0.05, 0.05, 0.2
STRAY_SHARE, SPATTER_POINTS = 0.003, 40


def stock(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ae_offset_mm, ap_mm) of the real part at x (mm), without probe noise."""
    wp = load_scenario("recontour").workpiece
    nominal = np.array([wp.ae_offset_mm(v) for v in x])
    top = max(wp.ae_offset_mm(v) for v in np.arange(X_FROM_MM, X_TO_MM, 0.01))
    # the extra height of the weld where it stands at (nearly) full height: in proportion to its height
    weld_um = np.where(nominal > 0.0, WELD_EXTRA_UM * nominal / top, 0.0)
    bump_um = BUMP_UM * np.exp(-0.5 * ((x - BUMP_AT_MM) / BUMP_SIGMA_MM) ** 2)
    ap0 = np.array([wp.ap_mm(v) for v in x])
    tilt_mm = AP_TILT_MM * (x - X_FROM_MM) / (X_TO_MM - X_FROM_MM)
    return nominal + (weld_um + bump_um) * 1e-3, ap0 + tilt_mm


def scan_rows() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x_mm, ae_offset_mm, ap_mm) of the profile scan."""
    x = np.round(np.arange(X_FROM_MM, X_TO_MM + STEP_MM / 2, STEP_MM), 6)
    offset_mm, ap_mm = stock(x)
    rng = np.random.default_rng(SEED)
    offset_mm = offset_mm + rng.normal(0.0, NOISE_OFFSET_UM, x.size) * 1e-3
    ap_mm = ap_mm + rng.normal(0.0, NOISE_AP_UM, x.size) * 1e-3
    return x, offset_mm, ap_mm


def cloud() -> np.ndarray:
    """The (n, 3) points (x, y, z; mm) of the point-cloud scan."""
    rng = np.random.default_rng(CLOUD_SEED)
    lines = np.arange(LINE_FROM_MM, X_TO_MM, LINE_PITCH_MM)
    offset_mm, ap_mm = stock(lines)
    parts = []
    for x, off, top in zip(lines, offset_mm, ap_mm, strict=True):
        z = np.arange(-Z_BELOW_MM + rng.uniform(0.0, Z_PITCH_MM), top, Z_PITCH_MM)
        y = off + rng.normal(0.0, NOISE_OFFSET_UM, z.size) * 1e-3
        z = z + rng.normal(0.0, NOISE_AP_UM, z.size) * 1e-3
        parts.append(np.column_stack([np.full(z.size, x), y, z]))
    pts = np.concatenate(parts)
    stray = rng.random(len(pts)) < STRAY_SHARE
    pts[stray, 1] += rng.choice([-1.0, 1.0], stray.sum()) * rng.uniform(0.1, 0.5, stray.sum())
    at = rng.integers(0, len(lines), SPATTER_POINTS)
    spatter = np.column_stack([lines[at], offset_mm[at], ap_mm[at] + rng.uniform(0.3, 1.0, SPATTER_POINTS)])
    return np.concatenate([pts, spatter])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--ply", type=Path, default=PLY)
    args = ap.parse_args()
    x, off, depth = scan_rows()
    lines = [
        f"# scan of the recontour part's stock: scripts/make_recontour_scan.py (seed {SEED})",
        "x_mm,ae_offset_mm,ap_mm",
    ]
    lines += [f"{a:.3f},{b:.5f},{c:.5f}" for a, b, c in zip(x, off, depth, strict=True)]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {args.out} ({x.size} points)")
    pts = cloud()
    vertex = np.empty(len(pts), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    vertex["x"], vertex["y"], vertex["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    el = plyfile.PlyElement.describe(vertex, "vertex")
    comments = [
        f"flank scan of the recontour part: scripts/make_recontour_scan.py (seed {CLOUD_SEED})",
        "frame: x along the path, y stock beyond the nominal surface, z above the floor; mm",
    ]
    plyfile.PlyData([el], text=False, byte_order="<", comments=comments).write(str(args.ply))
    print(f"wrote {args.ply} ({len(pts)} points)")


if __name__ == "__main__":
    main()
