"""Top-view maps of element fields (matplotlib PolyCollection)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

_OUTLINE_STYLES = ("--", ":", "-.")
"""Line style of the first, second, third tool outline: the punch (50 mm) and the hole
(52 mm) of the reference case lie 2 mm apart, too close for labels on the circles."""


def _draw_outlines(ax, outlines_mm) -> None:
    """Circles (radius in mm, label) about the axis, told apart by line style and named
    in a legend."""
    for k, (radius, name) in enumerate(outlines_mm):
        ax.add_patch(Circle((0, 0), radius, fill=False, lw=0.9, color="k", label=name,
                            ls=_OUTLINE_STYLES[k % len(_OUTLINE_STYLES)]))
    if len(outlines_mm):
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)


def top_view_map(node_x_m: np.ndarray, elem_nodes: np.ndarray, values: np.ndarray, *,
                 title: str, label: str, outlines_mm: list[tuple[float, str]] = (),
                 limit: float | None = None, cmap: str = "RdBu_r"):
    """Elements seen from +z coloured by ``values`` with a symmetric diverging scale.

    node_x_m [n, 3] current positions (m), elem_nodes [m, 4], values [m]; outlines_mm:
    circles (radius in mm, label) drawn on top, e.g. the punch and the hole.
    """
    xy = node_x_m[:, :2] * 1e3
    polys = xy[elem_nodes]
    lim = float(limit if limit is not None else max(np.max(np.abs(values)), 1e-9))
    fig, ax = plt.subplots(figsize=(6.8, 6))
    coll = PolyCollection(polys, array=values, cmap=cmap, edgecolors="none")
    coll.set_clim(-lim, lim)
    ax.add_collection(coll)
    _draw_outlines(ax, outlines_mm)
    ax.set_xlim(xy[:, 0].min(), xy[:, 0].max())
    ax.set_ylim(xy[:, 1].min(), xy[:, 1].max())
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(title, fontsize=10)
    bar = fig.colorbar(coll, ax=ax, shrink=0.85)
    bar.set_label(label)
    return fig


def defect_map(node_x_m: np.ndarray, elem_nodes: np.ndarray, classes: np.ndarray, *,
               title: str, face_labels: tuple[str, str],
               outlines_mm: list[tuple[float, str]] = ()):
    """Top views of the defect class on the two faces of a ply, side by side.

    classes [m, 2]: post.defects codes (none, meso, macro) per element and face.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    colours = ("#e8e8e8", "#f0a030", "#c0202a")
    names = ("none", "meso: in-plane waviness", "macro: out-of-plane fold")
    xy = node_x_m[:, :2] * 1e3
    polys = xy[elem_nodes]
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.6))
    for k, ax in enumerate(axes):
        coll = PolyCollection(polys, array=classes[:, k].astype(float),
                              cmap=ListedColormap(colours), edgecolors="none")
        coll.set_clim(-0.5, 2.5)
        ax.add_collection(coll)
        _draw_outlines(ax, outlines_mm)
        ax.set_xlim(xy[:, 0].min(), xy[:, 0].max())
        ax.set_ylim(xy[:, 1].min(), xy[:, 1].max())
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_title(face_labels[k], fontsize=9)
    axes[0].set_ylabel("y [mm]")
    fig.legend(handles=[Patch(color=c, label=n) for c, n in zip(colours, names, strict=True)],
               loc="lower center", ncol=3, fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(bottom=0.16)
    return fig


def history_plot(x, series: dict[str, np.ndarray], *, xlabel: str, ylabel: str, title: str):
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for name, y in series.items():
        ax.plot(x, y, lw=1.3, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
