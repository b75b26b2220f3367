"""Plots of run results (matplotlib, Agg backend)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_picture_frame(shear_rad, fnorm_N_per_m, law, direction: str, rmse_percent: float,
                       gamma_max_rad=None):
    """Simulated normalised force against the law over the shear angle."""
    fig, ax = plt.subplots(figsize=(7.5, 5))
    g = np.asarray(shear_rad)
    hist = np.maximum.accumulate(np.maximum(g, 0.0)) if gamma_max_rad is None else gamma_max_rad
    dense = np.linspace(min(0.0, g.min()), max(0.0, g.max()), 400)
    ax.plot(dense, law.fnorm(dense), color="0.6", lw=3, label="material law F_norm(γ)")
    ax.plot(g, law.fnorm(g, hist), color="0.3", lw=1, ls=":",
            label="law along the simulated path (with damage)")
    ax.plot(g, np.asarray(fnorm_N_per_m), color="tab:red", lw=1.4,
            label=f"simulation, eq. 1 (RMSE {rmse_percent:.2f} % of peak)")
    ax.set_xlabel("shear angle γ [rad]")
    ax.set_ylabel("normalised shear force F_norm [N/m]")
    ax.set_title(f"Picture-frame simulation, {direction} direction")
    ax.axhline(0, color="0.7", lw=0.6)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def plot_energies(time_s, energies: dict[str, np.ndarray], title: str):
    """Energy histories (J) over time (ms)."""
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for name, values in energies.items():
        ax.plot(np.asarray(time_s) * 1e3, values, label=name, lw=1.3)
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("energy [J]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig
