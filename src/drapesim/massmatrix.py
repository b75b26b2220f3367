"""Selective mass scaling along the mesh lines: a mass matrix that keeps the lumped
inertia of every uniform motion and of the motion normal to the ply, and makes the
relative motion of neighbours along and across each mesh line in the ply heavier, so
that the yarn tension wave slows and the explicit step grows (docs/decisions.md,
"Selective mass scaling").

A ply's mesh is structured: its element edges form two families of lines (corner 0→1
and 3→2 one, 0→3 and 1→2 the other). With D the lumped masses and, for family k,

    A_k(w) = D + w·Σ_segments m_s·(e_i − e_j)(e_i − e_j)ᵀ ⊗ P_s,

m_s the mean lumped mass of the segment's two nodes and P_s = t̂t̂ᵀ + b̂b̂ᵀ the projector
onto the plane of the segment's chord t̂ and the ply's direction across it b̂ (n̂ × t̂), the
mass matrix is

    M = A_1(β/2)·D⁻¹·A_2(β)·D⁻¹·A_1(β/2),

symmetric positive definite, with M·u = D·u for every uniform motion u. Where the ply is
flat P_s is its tangent plane whatever the angle between the yarns (a projector on the
chord alone lets a sheared ply's motion across both yarn families escape the added mass:
the picture frame became unstable at 10 times the step); where a line curves out of the
ply's plane (over the die edge) the chord's own direction, along which the yarn pulls,
keeps its added mass. Along the normal the masses stay lumped: the contacts, which push
there, see the masses their implicit correction assumes, and the correction's impulses
are applied through M (CoupledMass.respread). Each A_k is a set of block-tridiagonal
systems, one per line, so M⁻¹ costs three line solves, O(n).

Along a line of the second family the alternating mode gets the mass (1 + 4β) times the
lumped one, along the first (1 + 2β)² (A_1 acts twice; a weight that gave it 1 + 4β too
would leave the lines' ends too light), so β = (g² − 1)/4 lengthens the stable step, set
by the yarn tension wave, by about g (SMS_STEP_EFFICIENCY). A segment to a prescribed
node adds its mass to the free node alone (no coupling to a motion the update does not
compute).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drapesim.kernels.massmatrix import (
    advance_with_accelerations,
    factor_lines,
    gather_residual,
    kick_impulses,
    multiply_lines,
    node_normals,
    respread_kicks,
    scale_rows,
    solve_lines,
)
from drapesim.part import Part

SMS_STEP_EFFICIENCY = 0.92
"""The share of g·Δt_e (Δt_e the smallest element estimate) that a run with step factor g
takes: at the ply's edges the added masses are a little lighter than inside, and the
generalised eigenvalues of the yarn and hourglass stiffness with this matrix give a
stable step of 0.93–0.96·g·Δt_e for g = 2 to 20 at 20 and 10 mm elements
(tests/unit/test_massmatrix.py checks the bound)."""

REFRESH_EVERY = 10
"""Steps between rebuilds of the mass matrix at the current positions."""

FAMILY_EDGES = (((0, 1), (3, 2)), ((0, 3), (1, 2)))
"""Corner pairs (from, to) of each family of mesh lines in an element."""


def added_mass_ratio(step_factor: float) -> float:
    """β that lengthens the stable step by ``step_factor`` g: (g² − 1)/4."""
    return 0.25 * (step_factor * step_factor - 1.0)


def mesh_lines(elem_nodes: np.ndarray, node_count: int, family: int
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lines of one family of element edges.

    Returns line_ptr [L + 1], line_nodes [n] (every node once, the lines' nodes in
    order) and ``linked`` [n] bool, True where the node at that position is joined to the
    next one. ValueError where the edges do not form simple lines (a node with two
    successors, or a loop).
    """
    pairs = np.unique(np.concatenate([elem_nodes[:, [a, b]] for a, b in
                                      FAMILY_EDGES[family]]), axis=0)
    if (np.unique(pairs[:, 0]).size != pairs.shape[0]
            or np.unique(pairs[:, 1]).size != pairs.shape[0]):
        raise ValueError("the mesh's edges do not form simple lines (a node with two "
                         "neighbours on one side): selective mass scaling needs a "
                         "structured quadrilateral mesh")
    nxt = np.full(node_count, -1, dtype=np.int64)
    nxt[pairs[:, 0]] = pairs[:, 1]
    has_prev = np.zeros(node_count, dtype=bool)
    has_prev[pairs[:, 1]] = True
    order = np.empty(node_count, dtype=np.int64)
    linked = np.zeros(node_count, dtype=bool)
    ptr = [0]
    k = 0
    for start in np.flatnonzero(~has_prev):
        node = start
        while node >= 0:
            order[k] = node
            linked[k] = nxt[node] >= 0
            k += 1
            node = nxt[node]
        ptr.append(k)
    if k != node_count:
        raise ValueError("the mesh's edges close into a loop: selective mass scaling "
                         "needs open mesh lines")
    return np.array(ptr, dtype=np.int64), order, linked


@dataclass(frozen=True)
class MeshLines:
    """One family's lines and the mass m_s of each segment [n] (kg, by position: from
    that position to the next; 0 at a line's end and where a node is prescribed)."""

    line_ptr: np.ndarray
    line_nodes: np.ndarray
    segment_mass: np.ndarray

    @classmethod
    def of(cls, elem_nodes, node_mass, node_free, family: int) -> MeshLines:
        ptr, order, linked = mesh_lines(elem_nodes, node_mass.shape[0], family)
        nxt = np.flatnonzero(linked)
        i, j = order[nxt], order[nxt + 1]
        mass = np.zeros(order.shape[0])
        keep = (node_free[i] != 0) | (node_free[j] != 0)
        mass[nxt[keep]] = 0.5 * (node_mass[i[keep]] + node_mass[j[keep]])
        for a in (ptr, order, mass):
            a.flags.writeable = False
        return cls(ptr, order, mass)


@dataclass(frozen=True)
class SelectiveMass:
    """The fixed part of the selective mass scaling: the step factor, β, the lumped
    masses and both families' lines (the Model holds it)."""

    step_factor: float
    added_mass_ratio: float
    node_mass: np.ndarray
    node_free: np.ndarray
    lines: tuple

    @classmethod
    def build(cls, elem_nodes: np.ndarray, node_mass: np.ndarray, node_free: np.ndarray,
              step_factor: float) -> SelectiveMass:
        if not step_factor >= 1.0:
            raise ValueError(f"the step factor must be ≥ 1 (got {step_factor})")
        mass = np.ascontiguousarray(node_mass, dtype=float).copy()
        mass.flags.writeable = False
        free = np.ascontiguousarray(node_free, dtype=np.uint8).copy()
        free.flags.writeable = False
        return cls(float(step_factor), added_mass_ratio(step_factor), mass, free,
                   tuple(MeshLines.of(elem_nodes, mass, node_free, k) for k in (0, 1)))

    @property
    def stable_step_gain(self) -> float:
        """How many times the lumped masses' stability limit this matrix allows:
        SMS_STEP_EFFICIENCY·g."""
        return SMS_STEP_EFFICIENCY * self.step_factor

    def workspace(self, model) -> CoupledMass:
        """The matrix's State part for a run of ``model`` (its elements and corner
        lists give the ply normals), built at the reference positions."""
        return CoupledMass(self, model.elem_nodes, model.node_corner_ptr,
                           model.node_corner_index, model.node_X.copy())


_NO_SCALE = np.zeros(0)


@dataclass
class _Factor:
    lines: MeshLines
    weight: float
    diag: np.ndarray
    upper: np.ndarray
    gain: np.ndarray
    pivot_inv: np.ndarray

    @classmethod
    def allocate(cls, lines: MeshLines, weight: float) -> _Factor:
        n = lines.line_nodes.shape[0]
        return cls(lines, weight, np.zeros((n, 3, 3)), np.zeros((n, 3, 3)),
                   np.zeros((n, 3, 3)), np.zeros((n, 6)))

    def build(self, node_mass, node_free, node_x, normals) -> None:
        factor_lines(self.lines.line_ptr, self.lines.line_nodes, self.lines.segment_mass,
                     node_mass, node_free, node_x, normals, self.weight, self.diag,
                     self.upper, self.gain, self.pivot_inv)

    def solve(self, rhs, node_scale=_NO_SCALE) -> None:
        """rhs ← S·A⁻¹·rhs, S = diag(node_scale) (none where empty)."""
        solve_lines(self.lines.line_ptr, self.lines.line_nodes, self.gain,
                    self.pivot_inv, node_scale, rhs)

    def multiply(self, values, out) -> None:
        multiply_lines(self.lines.line_ptr, self.lines.line_nodes, self.diag, self.upper,
                       values, out)


@dataclass
class CoupledMass(Part):
    """The mass matrix M (module doc) of a run, a part of its State: built from the
    positions of every REFRESH_EVERY-th step's start (``factored_x``, checkpointed, so
    that a resumed run rebuilds the same matrix) and used by the update and the
    contacts' corrections of the steps until the next."""

    spec: SelectiveMass
    elem_nodes: np.ndarray
    node_corner_ptr: np.ndarray
    node_corner_index: np.ndarray
    factored_x: np.ndarray
    """The positions [n, 3] (m) the factors were last built at."""

    ARRAYS = ("factored_x",)

    def __post_init__(self):
        n = self.spec.node_mass.shape[0]
        self.normals = np.zeros((n, 3))
        # β/2: A_1 acts twice. (With w such that (1 + 4w)² = 1 + 4β, the alternating
        # motion of either family would get the same mass, but the lines' ends, where
        # a node has one segment, then limit the step to 0.6·g at g = 10.)
        self.outer = _Factor.allocate(self.spec.lines[0], 0.5 * self.spec.added_mass_ratio)
        self.middle = _Factor.allocate(self.spec.lines[1], self.spec.added_mass_ratio)
        self._scratch = np.zeros((n, 3))
        self._node_energy = np.zeros(n)
        self._build()

    def prepare(self, step: int, node_x: np.ndarray) -> None:
        """At a step's start: rebuild the factors at ``node_x`` [n, 3] every
        REFRESH_EVERY steps (the yarns' chords and the ply's normals turn little in
        between: the 10 mm reference case gives the same figures to 0.001° as with a
        rebuild at every step)."""
        if step % REFRESH_EVERY == 0:
            np.copyto(self.factored_x, node_x)
            self._build()

    def after_restore(self) -> None:
        self._build()

    def _build(self) -> None:
        spec, x = self.spec, self.factored_x
        node_normals(x, self.elem_nodes, self.node_corner_ptr, self.node_corner_index,
                     self.normals)
        self.outer.build(spec.node_mass, spec.node_free, x, self.normals)
        self.middle.build(spec.node_mass, spec.node_free, x, self.normals)

    def solve(self, rhs: np.ndarray) -> None:
        """Overwrite ``rhs`` [n, 3] with M⁻¹·rhs = A_1⁻¹·D·A_2⁻¹·D·A_1⁻¹·rhs."""
        mass = self.spec.node_mass
        self.outer.solve(rhs, mass)
        self.middle.solve(rhs, mass)
        self.outer.solve(rhs)

    def multiply(self, values: np.ndarray) -> np.ndarray:
        """M·values [n, 3] (a new array)."""
        inv = 1.0 / self.spec.node_mass
        a = np.empty_like(values)
        b = np.empty_like(values)
        self.outer.multiply(values, a)
        scale_rows(inv, a)
        self.middle.multiply(a, b)
        scale_rows(inv, b)
        self.outer.multiply(b, a)
        return a

    def kinetic_energy(self, node_free: np.ndarray, v_old: np.ndarray,
                       v_new: np.ndarray) -> float:
        """½·v̄ᵀ·M·v̄ [J] over the free nodes, v̄ the mean of two half-step velocities."""
        v = 0.5 * (v_old + v_new)
        v[node_free == 0] = 0.0
        return 0.5 * float(np.sum(v * self.multiply(v)))

    def advance(self, corner_force, node_corner_ptr, node_corner_index, node_ext_force,
                node_free, node_force, node_x, node_v, node_ext_work, dt: float) -> None:
        """The central-difference update of the free nodes with M: a = M⁻¹(f_ext − f)."""
        gather_residual(corner_force, node_corner_ptr, node_corner_index, node_ext_force,
                        node_free, node_force, self._scratch)
        self.solve(self._scratch)
        advance_with_accelerations(self._scratch, node_ext_force, node_free, node_x,
                                   node_v, node_ext_work, dt)

    def respread(self, node_free, v_before, node_v, node_x, dt: float) -> float:
        """Corrections that kicked nodes with their lumped masses (v_before → node_v)
        made ones of the coupled masses: the same impulses J, Δv = M⁻¹·J. Returns
        ½·Jᵀ(D⁻¹ − M⁻¹)J [J], the kinetic energy the lumped kicks' booking counted and
        the coupled ones do not give."""
        mass = self.spec.node_mass
        kick_impulses(mass, node_free, v_before, node_v, self._scratch, self._node_energy)
        lumped = float(np.sum(self._node_energy))
        self.solve(self._scratch)
        respread_kicks(mass, node_free, v_before, self._scratch, node_v, node_x, dt,
                       self._node_energy)
        coupled = float(np.sum(self._node_energy))
        return 0.5 * (lumped - coupled)
