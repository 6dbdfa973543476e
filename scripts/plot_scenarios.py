"""Plot every built-in scenario under every controller: force vs reference (with the reachable band),
slide command and position, the active estimate and trace P.

    python scripts/plot_scenarios.py [--out out/plots] [--seed 0]

Writes one PNG per scenario (four controllers side by side, the way the paper's Fig. 7 and 8 compare the
controlled with the uncontrolled cut).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from controller import MODES, builtin_names, load_scenario, simulate
from controller.metrics import reachable_band


def plot_scenario(name: str, out: Path, seed: int) -> Path:
    sc = load_scenario(name)
    duration = None if sc.duration_s else 6.0
    fig, axes = plt.subplots(4, len(MODES), figsize=(4.2 * len(MODES), 9), sharex=True, squeeze=False)
    for j, mode in enumerate(MODES):
        r = simulate(sc, controller=mode, seed=seed, duration_s=duration)
        m = r.metrics()
        idx, lo, hi = reachable_band(sc, r.data)
        ax = axes[0][j]
        ax.fill_between(r.t_s[idx], lo, hi, color="tab:green", alpha=0.12, label="reachable")
        ax.plot(r.t_s, r.force_n, lw=0.8, label="F mean/rev")
        ax.plot(r.t_s, r.reference_n, "k--", lw=0.8, label="F_ref")
        ax.set_title(f"{mode}: RMS {m['rms_error_n']:.2f} N, sat {m['saturated_fraction']:.0%}", fontsize=9)
        ax.set_ylim(0, max(r.reference_n.max(), r.force_n.max()) * 1.25)
        axes[1][j].plot(r.t_s, r.command_um, lw=0.6, label="command")
        axes[1][j].plot(r.t_s, r.slide_um, lw=0.8, label="slide")
        for lim in (-200, 200):
            axes[1][j].axhline(lim, color="r", lw=0.6, ls=":")
        for name_, lab in (("theta_a1", "a1"), ("theta_a2", "a2")):
            axes[2][j].plot(r.t_s, r.data[name_], lw=0.6, label=lab)
        axes[2][j].set_ylim(-2.5, 2.5)
        axes[3][j].semilogy(r.t_s, r.trace_p, lw=0.6)
        axes[3][j].set_xlabel("t (s)")
    axes[0][0].set_ylabel("force (N)")
    axes[1][0].set_ylabel("slide (µm)")
    axes[2][0].set_ylabel("θ active")
    axes[3][0].set_ylabel("trace P")
    axes[0][0].legend(fontsize=7, loc="lower right")
    axes[1][0].legend(fontsize=7)
    axes[2][0].legend(fontsize=7)
    fig.suptitle(f"{name}: {sc.description}", fontsize=10)
    fig.tight_layout()
    path = out / f"{name}.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/plots")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in builtin_names():
        print(plot_scenario(name, out, args.seed))


if __name__ == "__main__":
    main()
