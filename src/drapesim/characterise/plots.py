"""Figures of a calibration: raw curves with averages and rejects, decomposition, fit."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drapesim.characterise.fit import Decomposition  # noqa: E402
from drapesim.characterise.reduce import GroupAverage, NormalisedTest  # noqa: E402

_COLOURS = {("positive", True): "tab:blue", ("negative", True): "tab:orange",
            ("positive", False): "tab:green", ("negative", False): "tab:purple"}


def plot_tests(tests: list[NormalisedTest], averages: dict[tuple[str, bool], GroupAverage]):
    """Every test's normalised curve, the group averages, rejected tests marked."""
    rejected = {f for a in averages.values() for f in a.files_rejected}
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for t in tests:
        colour = _COLOURS[(t.direction, t.stitched)]
        if t.file in rejected:
            ax.plot(t.shear_rad, t.fnorm_N_per_m, color="red", lw=1.0,
                    ls="--", zorder=3)
            i = int(np.argmax(np.abs(t.shear_rad)))
            ax.annotate(f"rejected: {t.file}", (t.shear_rad[i], t.fnorm_N_per_m[i]),
                        fontsize=7, color="red", ha="right" if t.sign > 0 else "left")
        else:
            ax.plot(t.shear_rad, t.fnorm_N_per_m, color=colour, lw=0.5,
                    alpha=0.45)
    for key, a in averages.items():
        label = (f"{a.label.replace('_', ', ')}: mean of {len(a.files_used)}"
                 f" ({len(a.files_rejected)} rejected)")
        ax.plot(a.shear_rad, a.fnorm_N_per_m, color=_COLOURS[key], lw=2.2,
                label=label)
    ax.plot([], [], color="red", ls="--", label="rejected test")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.axvline(0, color="0.6", lw=0.6)
    ax.set_xlabel("shear angle γ [rad]")
    ax.set_ylabel("normalised shear force F_norm [N/m]")
    ax.set_title("Picture-frame tests: normalised curves and group averages")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    return fig


def plot_decomposition(averages: dict[tuple[str, bool], GroupAverage], dec: Decomposition):
    """Stitched and unstitched averages, the points behind the yarn fit, the stitch part."""
    law = dec.law
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    for key, a in averages.items():
        ax1.plot(a.shear_rad, a.fnorm_N_per_m, color=_COLOURS[key], lw=1.5,
                 label=a.label.replace("_", ", ") + " (mean)")
    lo = min(float(a.shear_rad.min()) for a in averages.values())
    hi = max(float(a.shear_rad.max()) for a in averages.values())
    g = np.linspace(lo, hi, 400)
    ax1.plot(dec.yarn_points_gamma_rad, dec.yarn_points_fnorm_N_per_m, "k.",
             ms=2.5, label="stitched points agreeing with unstitched (fit data)")
    ax1.plot(g, law.yarn_fnorm(g), "k-", lw=1.2,
             label="yarn rotation fit (5th order)")
    ax1.set_title("Yarn rotation")
    ax1.set_xlabel("shear angle γ [rad]")
    ax1.set_ylabel("F_norm [N/m]")
    ax1.legend(fontsize=7, loc="upper left")
    ax1.grid(alpha=0.3)

    st = law.stitch
    ax2.plot(dec.stitch_gamma_rad, dec.stitch_residual_N_per_m,
             color="tab:blue", lw=1.2, label="positive stitched mean − yarn fit")
    gp = np.linspace(0.0, float(dec.stitch_gamma_rad.max()), 400)
    ax2.plot(gp, law.stitch_fnorm(gp), "k-", lw=1.5, label="bilinear stitch fit")
    for value, name in ((st.slack_rad, "slack"), (st.damage_onset_rad, "damage onset"),
                        (st.failure_rad, "failure")):
        ax2.axvline(value, color="0.5", ls=":", lw=1)
        ax2.text(value, 20.0 + st.peak_N_per_m * 0.05, f" {name}\n {value:.3f} rad",
                 fontsize=7, rotation=90, va="bottom")
    ax2.set_title(f"Stitch: peak {st.peak_N_per_m:.0f} N/m")
    ax2.set_xlabel("shear angle γ [rad]")
    ax2.set_ylabel("F_stitch [N/m]")
    ax2.legend(fontsize=7, loc="upper right")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_fit(averages: dict[tuple[str, bool], GroupAverage], dec: Decomposition):
    """Fitted total against the averaged stitched curves of both directions."""
    law = dec.law
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for key in (("positive", True), ("negative", True)):
        a = averages.get(key)
        if a is None:
            continue
        m = a.fnorm_N_per_m
        s = a.std_N_per_m
        ax.fill_between(a.shear_rad, m - s, m + s, color=_COLOURS[key], alpha=0.2, lw=0)
        ax.plot(a.shear_rad, m, color=_COLOURS[key], lw=2,
                label=f"{a.direction} stitched: mean ± 1 s.d.")
        ax.plot(a.shear_rad, law.fnorm(a.shear_rad), "k--", lw=1.3)
    ax.plot([], [], "k--", label="fit: yarn rotation + stitch")
    ax.set_title(f"Fitted law against the test average (RMSE {dec.fit_rmse_percent:.2f} % "
                 "of peak)")
    ax.set_xlabel("shear angle γ [rad]")
    ax.set_ylabel("F_norm [N/m]")
    ax.axhline(0, color="0.6", lw=0.6)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    return fig
