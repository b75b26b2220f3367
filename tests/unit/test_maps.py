"""Top-view maps: symmetric colour limits and tool outlines that can be told apart."""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from drapesim.post.maps import defect_map, top_view_map


def _square_mesh(n: int = 4, size_m: float = 0.3):
    """n × n quads on a square of size_m centred on the axis: nodes [(n+1)², 3]."""
    s = np.linspace(-size_m / 2, size_m / 2, n + 1)
    x, y = np.meshgrid(s, s, indexing="ij")
    nodes = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    quads = [[i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1,
              i * (n + 1) + j + 1] for i in range(n) for j in range(n)]
    return nodes, np.array(quads)


def _outlines(ax):
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    return {c.get_label(): (c.get_radius(), c.get_linestyle()) for c in circles}


def test_shear_map_names_close_outlines_apart_and_keeps_symmetric_limits():
    nodes, quads = _square_mesh()
    values = np.linspace(-12.0, 30.0, quads.shape[0])
    fig = top_view_map(nodes, quads, values, title="t", label="γ [deg]",
                       outlines_mm=[(50.0, "punch"), (52.0, "hole")])
    ax = fig.axes[0]
    outlines = _outlines(ax)
    assert outlines.keys() == {"punch", "hole"}
    assert outlines["punch"][0] == 50.0 and outlines["hole"][0] == 52.0
    # 2 mm apart: told apart by line style and named in the legend, not by labels on them
    assert outlines["punch"][1] != outlines["hole"][1]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["punch", "hole"]
    assert ax.collections[0].get_clim() == (-30.0, 30.0)
    plt.close(fig)


def test_defect_map_draws_the_outlines_on_both_faces():
    nodes, quads = _square_mesh()
    classes = np.zeros((quads.shape[0], 2), dtype=int)
    fig = defect_map(nodes, quads, classes, title="t", face_labels=("convex", "concave"),
                     outlines_mm=[(50.0, "punch"), (52.0, "hole")])
    faces = [ax for ax in fig.axes if ax.get_title() in ("convex", "concave")]
    assert len(faces) == 2
    for ax in faces:
        assert set(_outlines(ax)) == {"punch", "hole"}
    plt.close(fig)
