"""The immutable Model: reference geometry, masses, laws and constraints of a run.

Everything here is computed once before the time loop. Arrays follow the
``entity_quantity`` naming of the architecture guide; shapes and units are given in the
attribute docstrings.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from drapesim.errors import InputError
from drapesim.kernels.bending import term_colours
from drapesim.materials import Fabric
from drapesim.mesh import PlyMesh

# bilinear shape-function derivatives at the element centre, nodes counter-clockwise
_DN_DXI = 0.25 * np.array([-1.0, 1.0, 1.0, -1.0])
_DN_DETA = 0.25 * np.array([-1.0, -1.0, 1.0, 1.0])
_HOURGLASS = np.array([1.0, -1.0, 1.0, -1.0])

DEFAULT_HOURGLASS_COEFFICIENT = 0.01
DEFAULT_SAFETY = 0.9
DEFAULT_BULK_VISCOSITY = 0.06
"""Linear bulk-viscosity coefficient b1 (the damping ratio it gives the highest mode);
0.06 is the customary explicit-code default."""


@dataclass(frozen=True)
class ElementGeometry:
    elem_area0: np.ndarray
    """Reference area [m²], shape [m]."""
    elem_dNdG: np.ndarray
    """Derivative of each shape function along yarn i at the centre [1/m], shape [m, 2, 4]:
    a_i = F·G_i = Σ_a elem_dNdG[e, i, a]·x_a."""
    elem_hg_vector: np.ndarray
    """Flanagan–Belytschko hourglass base vector γ_a [-], shape [m, 4]; Σ_a γ_a x_a = 0
    for every linear field."""
    elem_grad_sq: np.ndarray
    """Σ_a |∇N_a|² at the centre [1/m²], shape [m]."""


def element_geometry(node_X: np.ndarray, elem_nodes: np.ndarray,
                     elem_G: np.ndarray) -> ElementGeometry:
    """One-point-quadrature reference quantities of 4-node membrane elements.

    Each element is described in its own plane (normal from the diagonals; a warped
    reference element is projected onto it), with the first local axis along G1.
    """
    X = node_X[elem_nodes]  # [m,4,3]
    centre = X.mean(axis=1, keepdims=True)
    normal = np.cross(X[:, 2] - X[:, 0], X[:, 3] - X[:, 1])
    nlen = np.linalg.norm(normal, axis=1)
    if np.any(nlen <= 0.0):
        bad = int(np.argmin(nlen))
        raise InputError(f"element {bad} is degenerate (zero area)")
    normal /= nlen[:, None]
    g1 = elem_G[:, 0] - np.einsum("mk,mk->m", elem_G[:, 0], normal)[:, None] * normal
    e1 = g1 / np.linalg.norm(g1, axis=1)[:, None]
    e2 = np.cross(normal, e1)
    rel = X - centre
    xi = np.einsum("mak,mk->ma", rel, e1)
    eta = np.einsum("mak,mk->ma", rel, e2)
    # J = [[dx/dξ, dx/dη], [dy/dξ, dy/dη]] at the centre
    j11 = xi @ _DN_DXI
    j12 = xi @ _DN_DETA
    j21 = eta @ _DN_DXI
    j22 = eta @ _DN_DETA
    det = j11 * j22 - j12 * j21
    if np.any(det <= 0.0):
        bad = int(np.argmin(det))
        raise InputError(f"element {bad} is inverted or clockwise (expected nodes "
                         "counter-clockwise about the normal)")
    # B_a = J^{-T} (dN/dξ, dN/dη)
    bx = (j22[:, None] * _DN_DXI[None, :] - j21[:, None] * _DN_DETA[None, :]) / det[:, None]
    by = (-j12[:, None] * _DN_DXI[None, :] + j11[:, None] * _DN_DETA[None, :]) / det[:, None]
    dNdG = np.empty((X.shape[0], 2, 4))
    for i in range(2):
        gx = np.einsum("mk,mk->m", elem_G[:, i], e1)
        gy = np.einsum("mk,mk->m", elem_G[:, i], e2)
        glen = np.hypot(gx, gy)
        dNdG[:, i] = (gx / glen)[:, None] * bx + (gy / glen)[:, None] * by
    hx = xi @ _HOURGLASS
    hy = eta @ _HOURGLASS
    hg = 0.25 * (_HOURGLASS[None, :] - hx[:, None] * bx - hy[:, None] * by)
    return ElementGeometry(elem_area0=4.0 * det, elem_dNdG=np.ascontiguousarray(dNdG),
                           elem_hg_vector=np.ascontiguousarray(hg),
                           elem_grad_sq=np.sum(bx**2 + by**2, axis=1))


def freeze_arrays(record) -> None:
    """Make every numpy array field of a dataclass instance read-only."""
    for f in dataclasses.fields(record):
        value = getattr(record, f.name)
        if isinstance(value, np.ndarray):
            value.flags.writeable = False


def node_corner_lists(elem_nodes: np.ndarray, node_count: int):
    """CSR lists node → corners (flat index 4·e + a), in a fixed order.

    Gathering corner forces through them is race-free and gives the same sums whatever
    the thread count.
    """
    flat = elem_nodes.ravel()
    order = np.argsort(flat, kind="stable").astype(np.int64)
    counts = np.bincount(flat, minlength=node_count)
    ptr = np.zeros(node_count + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    return ptr, order


@dataclass(frozen=True)
class Model:
    """Static description of a membrane run; never modified by the time loop."""

    fabric: Fabric
    node_X: np.ndarray
    """Reference node positions [m], shape [n, 3]."""
    node_mass: np.ndarray
    """Lumped nodal mass including mass scaling [kg], shape [n]."""
    node_free: np.ndarray
    """1 where the node moves under forces, 0 where its motion is prescribed; [n] uint8."""
    node_corner_ptr: np.ndarray
    node_corner_index: np.ndarray
    elem_nodes: np.ndarray
    """Connectivity, shape [m, 4], int64."""
    elem_G: np.ndarray
    """Reference yarn directions, shape [m, 2, 3]."""
    elem_ply: np.ndarray
    """Ply index of each element, shape [m], int64."""
    elem_yarn_weight: np.ndarray
    """1/0 per yarn family present, shape [m, 2]."""
    elem_shear_weight: np.ndarray
    """1 where both families are present (the element has shear stiffness), shape [m]."""
    elem_area0: np.ndarray
    elem_dNdG: np.ndarray
    elem_hg_vector: np.ndarray
    elem_hg_stiffness: np.ndarray
    """Hourglass stiffness k [N/m], shape [m]: c_hg·E·t·A0·Σ|∇N_a|²."""
    elem_viscosity: np.ndarray
    """Yarn bulk viscosity η [N·s/m], shape [m]: b1·√(E·t·ρ_A,e)·L_e, so that the
    element's highest mode has the damping ratio b1."""
    elem_density_scale: np.ndarray
    """Mass-scaling factor of each element's density, shape [m] (1 = none)."""
    elem_critical_step_s: np.ndarray
    """Element stability limit 2/ω_e before the safety factor [s], shape [m]."""
    time_step_s: float
    """The step the run uses (safety · min critical step, after mass scaling) [s]."""
    safety: float
    hourglass_coefficient: float
    bulk_viscosity: float
    physical_mass_kg: float
    added_mass_kg: float
    ply_count: int = 1
    hourglass_out_of_plane: float = 0.0
    """β: share of the hourglass stiffness kept for the out-of-plane hourglass."""
    reference_time_step_s: float = 0.0
    """The step of the plain explicit scheme (f = 1, the same masses) [s]: the contact
    penalties k = α·m/Δt² are taken at it, so that they do not soften when the yarn
    stiffness scaling lengthens the step (0: time_step_s)."""
    yarn_modulus_factor: float = 1.0
    """f: the yarns' tensile stiffness E·t is taken f times (yarn stiffness scaling, a
    longer stable step by 1/√f); their compressive stiffness κ·E·t and the hourglass
    stiffness stay those of the material (docs/decisions.md)."""
    ply_fabrics: tuple = ()
    """The material of each ply where they are not all ``fabric`` (empty: ``fabric``
    for all)."""
    selective_mass: object = None
    """drapesim.massmatrix.SelectiveMass where selective mass scaling lengthens the step
    (the update then solves with its mass matrix), else None (lumped masses)."""
    elem_neighbour: np.ndarray | None = None
    """The element across each of an element's edges within its ply (−1: none or no
    shear stiffness), shape [m, 4] int64; None where no ply has a shear-gradient
    stiffness (the material's ``shear_gradient_N_m``)."""
    elem_neighbour_weight: np.ndarray | None = None
    """w = D·L_edge/d_centres [J] of each of those edges (D of the ply's material, the
    reference edge length over the distance of the two element centres), shape [m, 4]:
    the shear-gradient energy is ½·Σ_edges w·(γ_e − γ_f)²."""
    bending: BendingStencils | None = None
    """The out-of-plane bending terms of the yarn lines (kernels.bending); None where no
    ply's material has a bending rigidity."""

    @property
    def has_shear_gradient(self) -> bool:
        return self.elem_neighbour is not None

    @property
    def has_bending(self) -> bool:
        return self.bending is not None

    @property
    def long_step(self) -> bool:
        """Whether the run's step is longer than the plain explicit one (yarn stiffness
        scaling or selective mass scaling): the contact penalties are then taken at the
        plain step and made implicit."""
        return ((self.yarn_modulus_factor != 1.0 or self.selective_mass is not None)
                and self.reference_time_step_s > 0.0)

    def __post_init__(self):
        # immutable to the last element: the time loop, the stages and the output only
        # read the Model (what changes is in drapesim.state.State); an attempt to write
        # raises at once instead of corrupting the next run built from it
        freeze_arrays(self)

    @property
    def node_count(self) -> int:
        return int(self.node_X.shape[0])

    @property
    def element_count(self) -> int:
        return int(self.elem_nodes.shape[0])

    @property
    def added_mass_percent(self) -> float:
        return 100.0 * self.added_mass_kg / self.physical_mass_kg

    def fabric_of_ply(self, ply: int) -> Fabric:
        return self.ply_fabrics[ply] if self.ply_fabrics else self.fabric

    def law_slices(self) -> list[tuple[int, int, tuple]]:
        """(first element, end, law_args) of each run of consecutive elements whose plies
        share a material: one slice over all elements where every ply has the same."""
        if not self.ply_fabrics:
            return [(0, self.element_count, self.law_args())]
        # plies are contiguous in element order: a run ends where the material changes
        ends = np.flatnonzero(np.diff(self.elem_ply)) + 1
        slices, previous = [], None
        for e0, e1 in zip([0, *ends.tolist()], [*ends.tolist(), self.element_count],
                          strict=True):
            fabric = self.fabric_of_ply(int(self.elem_ply[e0]))
            if fabric is previous:
                slices[-1] = (slices[-1][0], e1, slices[-1][2])
            else:
                slices.append((e0, e1, self.law_args(fabric)))
            previous = fabric
        return slices

    def law_args(self, fabric: Fabric | None = None):
        """Scalars and arrays of the material (``fabric``, else the model's) that the
        membrane kernel takes."""
        f = self.fabric if fabric is None else fabric
        scale = self.yarn_modulus_factor
        # the compressive stiffness κ·E·t is the material's whatever the scaling
        return (scale * f.tension_stiffness_N_per_m, f.compression_ratio / scale,
                *f.shear.kernel_args())


def element_critical_steps(geom: ElementGeometry, yarn_weight: np.ndarray,
                           hg_stiffness: np.ndarray, tension_stiffness: float,
                           areal_density: np.ndarray) -> np.ndarray:
    """2/ω_e with ω_e² = 4/(ρ_A·A0)·(E·t·A0·max_i |∂N/∂G_i|² + k_hg·Σγ_a²) [s].

    The bound follows from the element eigenvalue inequality with the element's share
    (a quarter) of its mass at each node; for a square element aligned with the yarns it
    is L/c·(1 + c_hg/2)^(-1/2), c = √(E·t/ρ_A) — the 1-D bar limit.
    """
    d2 = np.sum(geom.elem_dNdG**2, axis=2)  # [m,2]
    yarn_term = tension_stiffness * geom.elem_area0 * np.max(d2 * yarn_weight, axis=1)
    hg_term = hg_stiffness * np.sum(geom.elem_hg_vector**2, axis=1)
    omega2 = 4.0 / (areal_density * geom.elem_area0) * (yarn_term + hg_term)
    return 2.0 / np.sqrt(omega2)


def element_neighbours(node_X: np.ndarray, elem_nodes: np.ndarray,
                       elem_shear_weight: np.ndarray,
                       elem_stiffness_N_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge neighbours of 4-node elements and the weights of the shear-gradient energy.

    Returns (neighbour [m, 4] int64, weight [m, 4] J): across edge k (corners k, k+1)
    the element sharing both its nodes, or −1 at a boundary, where either element has
    no shear stiffness, or where the two have no gradient stiffness; weight
    D·L_edge/d_centres with D the mean of the two elements' ``elem_stiffness_N_m`` [m]
    and lengths in the reference configuration.
    """
    m = elem_nodes.shape[0]
    a = elem_nodes.reshape(-1)
    b = np.roll(elem_nodes, -1, axis=1).reshape(-1)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    order = np.lexsort((hi, lo))
    same = (lo[order][1:] == lo[order][:-1]) & (hi[order][1:] == hi[order][:-1])
    first, second = order[:-1][same], order[1:][same]
    neighbour = np.full(4 * m, -1, dtype=np.int64)
    neighbour[first] = second // 4
    neighbour[second] = first // 4
    neighbour = neighbour.reshape(m, 4)
    centre = node_X[elem_nodes].mean(axis=1)
    edge = node_X[np.roll(elem_nodes, -1, axis=1)] - node_X[elem_nodes]  # [m, 4, 3]
    length = np.linalg.norm(edge, axis=2)
    other = np.where(neighbour >= 0, neighbour, np.arange(m)[:, None])
    distance = np.linalg.norm(centre[other] - centre[:, None, :], axis=2)
    stiffness = 0.5 * (elem_stiffness_N_m[:, None] + elem_stiffness_N_m[other])
    keep = ((neighbour >= 0) & (elem_shear_weight[:, None] > 0)
            & (elem_shear_weight[other] > 0) & (stiffness > 0.0))
    neighbour[~keep] = -1
    weight = np.where(keep, stiffness * length / np.where(keep, distance, 1.0), 0.0)
    return neighbour, np.ascontiguousarray(weight)


@dataclass(frozen=True)
class BendingStencils:
    """The yarn lines' bending terms (kernels.bending): one per node that has a
    neighbour on either side along at least one yarn family, holding both families."""

    stencil: np.ndarray
    """Node indices [q, 5] int64: before the node along family 0, the node, after it
    along family 0, then before and after it along family 1 (the node itself where a
    neighbour is missing)."""
    coefficient: np.ndarray
    """c₋, c₀, c₊ of family 0, then of family 1 [q, 6] (1/m²): the second differences
    along the lines, from the reference lengths; zeros for a family without a term at
    the node."""
    stiffness: np.ndarray
    """K = B·A [q, 2] (J·m²) per family: the rigidity B [N·m] times the node's reference
    area A (half the two segments along the line times half the two across it); 0 for a
    family without a term at the node."""
    colour_ptr: np.ndarray
    """[c + 1] int64: the terms are sorted by colour (kernels.bending.term_colours),
    colour c being rows colour_ptr[c]:colour_ptr[c + 1]; no two terms of a colour share
    a node."""
    nodes: np.ndarray
    """[k] int64: the nodes that some term moves, ascending."""
    critical_step_s: float
    """The stability limit 2/ω of the stiffest line alone on lumped masses [s]."""

    def __post_init__(self):
        freeze_arrays(self)


def bending_stencils(node_X: np.ndarray, elem_nodes: np.ndarray, elem_G: np.ndarray,
                     node_rigidity_N_m: np.ndarray,
                     node_mass: np.ndarray) -> BendingStencils | None:
    """The bending terms of the yarn lines of structured, yarn-aligned plies.

    An element edge belongs to the family whose reference direction (the element's
    G1 or G2) it follows more closely; along that family a node's neighbours are the
    other ends of its edges, before or after it by the sign of the edge along G_f.
    A family has a line term at a node with neighbours on both sides along it and at
    least one across it (for the normal). ``node_rigidity_N_m`` [n]: B of each node's
    ply (0: no terms there). None when no node has a term.
    """
    n = node_X.shape[0]
    a = elem_nodes.reshape(-1)
    b = np.roll(elem_nodes, -1, axis=1).reshape(-1)
    g = np.repeat(elem_G, 4, axis=0)  # [4m, 2, 3]: each edge's element directions
    edge = node_X[b] - node_X[a]
    along = np.einsum("ek,efk->ef", edge, g)  # [4m, 2]
    family = (np.abs(along[:, 1]) > np.abs(along[:, 0])).astype(np.int64)
    sign = along[np.arange(a.size), family] > 0.0
    # neighbour[node, family, after?]: both directions of every edge
    neighbour = np.full((n, 2, 2), -1, dtype=np.int64)
    neighbour[a, family, sign.astype(np.int64)] = b
    neighbour[b, family, (~sign).astype(np.int64)] = a
    node = np.arange(n)
    # the stencil's columns, the node itself for a missing neighbour
    column = [np.where(neighbour[:, f, side] >= 0, neighbour[:, f, side], node)
              for f in (0, 1) for side in (0, 1)]
    has_line = []
    coefficient = np.zeros((n, 6))
    stiffness = np.zeros((n, 2))
    omega_sq = np.zeros(n)
    for f in (0, 1):
        prev, nxt = neighbour[:, f, 0], neighbour[:, f, 1]
        across = (neighbour[:, 1 - f, 0] >= 0) | (neighbour[:, 1 - f, 1] >= 0)
        line = (prev >= 0) & (nxt >= 0) & across & (node_rigidity_N_m > 0.0)
        has_line.append(line)
        before, after = column[2 * f][line], column[2 * f + 1][line]
        cp, cm = column[2 * (1 - f) + 1][line], column[2 * (1 - f)][line]
        i = node[line]
        length_next = np.linalg.norm(node_X[after] - node_X[i], axis=1)
        length_prev = np.linalg.norm(node_X[i] - node_X[before], axis=1)
        width = 0.5 * (np.linalg.norm(node_X[cp] - node_X[i], axis=1)
                       + np.linalg.norm(node_X[i] - node_X[cm], axis=1))
        span = length_next + length_prev
        c_next = 2.0 / (length_next * span)
        c_prev = 2.0 / (length_prev * span)
        k = node_rigidity_N_m[i] * width * 0.5 * span
        coefficient[i, 3 * f:3 * f + 3] = np.stack([c_prev, -(c_prev + c_next), c_next],
                                                   axis=1)
        stiffness[i, f] = k
        # a bound on the highest frequency (Gershgorin): the line's second difference
        # squared, (Σ|c|)² = 16/h² per h² on a uniform line, for both families, on the
        # line's lightest node
        lightest = np.minimum(np.minimum(node_mass[before], node_mass[i]), node_mass[after])
        omega_sq[i] = np.maximum(omega_sq[i],
                                 2.0 * k * (2.0 * (c_prev + c_next)) ** 2 / lightest)
    keep = has_line[0] | has_line[1]
    if not keep.any():
        return None
    stencil = np.ascontiguousarray(
        np.stack([column[0], node, column[1], column[2], column[3]], axis=1)[keep])
    colour = term_colours(stencil, n)
    if colour.max() >= 63:  # (the colouring's masks hold 63 colours; a term meets ≤ 20)
        raise RuntimeError(f"bending terms need {colour.max() + 1} colours")
    order = np.argsort(colour, kind="stable")
    colour_ptr = np.searchsorted(colour[order], np.arange(colour.max() + 2))
    return BendingStencils(
        stencil=np.ascontiguousarray(stencil[order]),
        coefficient=np.ascontiguousarray(coefficient[keep][order]),
        stiffness=np.ascontiguousarray(stiffness[keep][order]),
        colour_ptr=colour_ptr.astype(np.int64), nodes=np.unique(stencil),
        critical_step_s=float(2.0 / np.sqrt(omega_sq[keep].max())))


def check_yarn_modulus_factor(fabric: Fabric, factor: float, field: str) -> None:
    """InputError naming ``field`` unless the yarn stiffness scaling ``factor`` lies in
    [κ, 1], κ the material's compression ratio: below it the yarns would be stiffer in
    compression than in tension."""
    kappa = fabric.compression_ratio
    if not (kappa <= factor <= 1.0 and factor > 0.0):
        raise InputError(f"the yarn modulus factor must lie in [{kappa:g}, 1] (the "
                         "material's compression ratio up to 1: the tensile stiffness "
                         f"may not fall below the compressive one; got {factor:g}; "
                         "forming's default is 0.1, 1 the plain explicit scheme)",
                         field=field)


def build_model(meshes: list[PlyMesh], fabric: Fabric, *,
                ply_fabrics: list[Fabric] | None = None,
                prescribed_nodes: np.ndarray | None = None,
                hourglass_coefficient: float = DEFAULT_HOURGLASS_COEFFICIENT,
                safety: float = DEFAULT_SAFETY,
                bulk_viscosity: float = DEFAULT_BULK_VISCOSITY,
                hourglass_out_of_plane: float = 0.0,
                target_time_step_s: float | None = None,
                yarn_modulus_factor: float = 1.0,
                selective_mass_step_factor: float = 1.0) -> Model:
    """Assemble plies into one Model.

    Parameters
    ----------
    meshes
        One mesh per ply (their nodes are not shared).
    ply_fabrics
        The material of each ply (None: ``fabric`` for all).
    prescribed_nodes
        Global node indices whose motion the scenario prescribes.
    target_time_step_s
        Mass scaling: elements whose stable step is smaller get a heavier density so
        that the run can use this step. None: no mass scaling.
    yarn_modulus_factor
        Yarn stiffness scaling: the tensile stiffness E·t taken this many times (in
        [κ, 1], κ the material's compression ratio), the compressive stiffness κ·E·t
        and the hourglass stiffness unchanged. The stable step, set by the tension
        wave, grows by 1/√f. 1: the material as it is (the plain explicit reference).
    selective_mass_step_factor
        g ≥ 1: selective mass scaling along the mesh lines (drapesim.massmatrix) that
        lengthens the stable step by g, the lumped inertia of any uniform motion kept.
        1: lumped masses.
    """
    if not 0.0 < safety <= 10.0:
        # above 1 the step exceeds the stability estimate: allowed (to study or
        # demonstrate instability), the solver's checks stop such a run
        raise InputError(f"time-step safety factor must lie in (0, 10] (got {safety})")
    if hourglass_coefficient < 0.0:
        raise InputError("hourglass coefficient must be ≥ 0")
    if not 0.0 <= bulk_viscosity < 1.0:
        raise InputError(f"bulk viscosity must lie in [0, 1) (got {bulk_viscosity})")
    offsets = np.cumsum([0] + [m.node_count for m in meshes])
    node_X = np.concatenate([m.node_X for m in meshes])
    elem_nodes = np.concatenate([m.elem_nodes + off for m, off in zip(meshes, offsets,
                                                                         strict=False)])
    elem_G = np.concatenate([m.elem_G for m in meshes])
    yarn_w = np.concatenate([m.elem_yarn_present for m in meshes])
    elem_ply = np.concatenate([np.full(m.element_count, k, dtype=np.int64)
                               for k, m in enumerate(meshes)])
    geom = element_geometry(node_X, elem_nodes, elem_G)
    fabrics = list(ply_fabrics) if ply_fabrics is not None else [fabric] * len(meshes)
    if len(fabrics) != len(meshes):
        raise ValueError(f"{len(fabrics)} ply materials for {len(meshes)} plies")
    for f in {id(f): f for f in fabrics}.values():
        check_yarn_modulus_factor(f, yarn_modulus_factor, "numerics.yarn_modulus_factor")
    # per element, from its ply's material (the same numbers everywhere for one)
    tension = np.array([f.tension_stiffness_N_per_m for f in fabrics])[elem_ply]
    # the hourglass stiffness is the material's: scaling E·t must not soften it
    hg_k = hourglass_coefficient * tension * geom.elem_area0 * geom.elem_grad_sq
    kt = yarn_modulus_factor * tension
    rho = np.array([f.areal_density_kg_per_m2 for f in fabrics])[elem_ply]
    # damping of the highest mode by b1 shortens its stability limit by √(1+b1²) − b1
    damping_factor = np.sqrt(1.0 + bulk_viscosity**2) - bulk_viscosity
    crit = damping_factor * element_critical_steps(geom, yarn_w, hg_k, kt, rho)
    scale = np.ones(len(elem_nodes))
    if target_time_step_s is not None:
        if not target_time_step_s > 0:
            raise InputError("target time step must be positive")
        need = safety * crit < target_time_step_s
        # ω ∝ ρ^(-1/2): the density that brings the element's step up to the target
        scale[need] = (target_time_step_s / (safety * crit[need])) ** 2
        crit = crit * np.sqrt(scale)
    elem_mass = rho * scale * geom.elem_area0
    # L_e from the undamped element limit: L_e = c·Δt_e/damping_factor
    length = np.sqrt(kt / (rho * scale)) * crit / damping_factor
    viscosity = bulk_viscosity * np.sqrt(kt * rho * scale) * length
    node_count = node_X.shape[0]
    node_mass = np.bincount(elem_nodes.ravel(), weights=np.repeat(0.25 * elem_mass, 4),
                            minlength=node_count)
    node_free = np.ones(node_count, dtype=np.uint8)
    if prescribed_nodes is not None:
        node_free[np.asarray(prescribed_nodes, dtype=np.int64)] = 0
    ptr, idx = node_corner_lists(elem_nodes, node_count)
    physical = float(np.sum(rho * geom.elem_area0))
    time_step = float(safety * crit.min())
    if target_time_step_s is not None:
        time_step = min(time_step, target_time_step_s)
    reference_step = time_step
    selective = None
    if selective_mass_step_factor != 1.0:
        if not selective_mass_step_factor > 1.0:
            raise InputError("the selective mass scaling's step factor must be ≥ 1 (got "
                             f"{selective_mass_step_factor:g}; 1 for lumped masses)",
                             field="numerics.selective_mass_step_factor")
        from drapesim.massmatrix import SMS_STEP_EFFICIENCY, SelectiveMass
        selective = SelectiveMass.build(elem_nodes, node_mass, node_free,
                                        selective_mass_step_factor)
        # (this order of the products: checkpoints record the step to the last bit)
        time_step = float(safety * crit.min() * selective_mass_step_factor
                          * SMS_STEP_EFFICIENCY)
        # the highest modes are g² times heavier: g times the viscosity keeps their
        # damping ratio (and so the damped stability factor) that of the lumped masses
        viscosity = viscosity * selective_mass_step_factor
        if target_time_step_s is not None:
            time_step = min(time_step, target_time_step_s)
    if yarn_modulus_factor != 1.0 or selective is not None:
        # the same model (masses included) with the material's E·t
        crit_true = damping_factor * np.sqrt(scale) * element_critical_steps(
            geom, yarn_w, hg_k, tension, rho)
        reference_step = float(safety * crit_true.min())
        if target_time_step_s is not None:
            reference_step = min(reference_step, target_time_step_s)
    shear_weight = (yarn_w.min(axis=1) > 0).astype(float)
    neighbour = neighbour_weight = None
    gradient = np.array([f.shear_gradient_N_m for f in fabrics])[elem_ply]
    if np.any(gradient > 0.0):
        neighbour, neighbour_weight = element_neighbours(node_X, elem_nodes, shear_weight,
                                                         gradient)
    bending = None
    rigidity = np.array([f.bending_rigidity_N_m for f in fabrics])[elem_ply]
    if np.any(rigidity > 0.0):
        node_rigidity = np.zeros(node_count)
        np.maximum.at(node_rigidity, elem_nodes.ravel(), np.repeat(rigidity, 4))
        bending = bending_stencils(node_X, elem_nodes, elem_G, node_rigidity, node_mass)
        if bending is not None and safety * bending.critical_step_s < time_step:
            # a bending rigidity far beyond a fabric's, or elements far below a mm
            time_step = safety * bending.critical_step_s
            reference_step = min(reference_step, time_step)
    return Model(
        bending=bending,
        elem_neighbour=neighbour, elem_neighbour_weight=neighbour_weight,
        fabric=fabric, node_X=node_X, node_mass=node_mass, node_free=node_free,
        node_corner_ptr=ptr, node_corner_index=idx, elem_nodes=elem_nodes, elem_G=elem_G,
        elem_ply=elem_ply, elem_yarn_weight=yarn_w,
        elem_shear_weight=shear_weight,
        elem_area0=geom.elem_area0, elem_dNdG=geom.elem_dNdG,
        elem_hg_vector=geom.elem_hg_vector, elem_hg_stiffness=hg_k,
        elem_viscosity=viscosity, bulk_viscosity=bulk_viscosity,
        hourglass_out_of_plane=hourglass_out_of_plane,
        elem_density_scale=scale, elem_critical_step_s=crit, time_step_s=time_step,
        safety=safety, hourglass_coefficient=hourglass_coefficient,
        physical_mass_kg=physical, added_mass_kg=float(np.sum(elem_mass)) - physical,
        ply_count=len(meshes), yarn_modulus_factor=float(yarn_modulus_factor),
        reference_time_step_s=reference_step,
        ply_fabrics=(tuple(fabrics) if any(f is not fabric for f in fabrics) else ()),
        selective_mass=selective,
    )
