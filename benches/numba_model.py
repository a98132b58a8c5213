"""The drill-string model of SPEC sections 1-4 in NumPy, written independently of the engine.

Used by ``benches/numba_baseline.py``: it builds, from a configuration (the engine's parameter
dict, ``Config.engine_dict()``), the finite-element model, the prestressed state, the geometric
stiffness, the modes, the reduced model in either basis (or the full-order model) and the
Newmark step operators that the numba loop of ``benches/numba_kernel.py`` integrates.

Conventions (SPEC 1-3): nodes ``0..N`` from the top (``x = 0``) to the bit; ``u > 0`` downward;
the axial and torsional fields are independent in ``M``, ``K``, ``K_g(u_S)`` and ``C``, so each
field is assembled on its own (dense ``(N+1) x (N+1)`` matrices: small enough here).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import scipy.linalg

NEWMARK_BETA = 0.25


# ---------------------------------------------------------------------------------------------
# finite elements, prestressed state (SPEC 1-2)


@dataclasses.dataclass
class Field:
    """One field (axial or torsional) over the nodes ``0..N``: mass, ``K``, ``K_g``."""

    mass: np.ndarray
    stiffness: np.ndarray
    geometric: np.ndarray

    @property
    def tangent(self) -> np.ndarray:
        return self.stiffness + self.geometric

    def damping(self, alpha: float, beta: float) -> np.ndarray:
        return alpha * self.mass + beta * self.tangent


@dataclasses.dataclass
class FiniteElements:
    elements: int
    element_length: float
    pipe_elements: int
    gravity_load: np.ndarray
    reaction: float
    static_displacement: np.ndarray  # u_S per node (m), top clamped
    axial: Field
    torsional: Field

    @property
    def nodes(self) -> int:
        return self.elements + 1

    @property
    def stress_element(self) -> int:
        """The drill-pipe element that ends at ``x = L_dp`` (SPEC 5)."""
        return self.pipe_elements - 1


def _assemble(n_el: int, per_element: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Sum of ``per_element[i] * local`` on the nodes ``(i, i+1)``."""
    out = np.zeros((n_el + 1, n_el + 1))
    for i in range(n_el):
        out[i : i + 2, i : i + 2] += per_element[i] * local
    return out


def finite_elements(p: dict[str, Any], reaction: float) -> FiniteElements:
    """Eq. 3-22 with linear two-node elements; ``reaction`` is ``f_c`` in N."""
    s = p["string"]
    n_el = int(s["elements"])
    length = s["drill_pipe_length"] + s["drill_collar_length"]
    le = length / n_el
    pipe = int(round(s["drill_pipe_length"] / le))
    e_mod = s["young_modulus"]
    g_mod = e_mod / (2.0 * (1.0 + s["poisson_ratio"]))
    rho = s["density"]

    def section(outer: float) -> tuple[float, float]:
        inner = s["inner_diameter"]
        return math.pi / 4 * (outer**2 - inner**2), math.pi / 32 * (outer**4 - inner**4)

    a_dp, ip_dp = section(s["pipe_outer_diameter"])
    a_dc, ip_dc = section(s["collar_outer_diameter"])
    area = np.where(np.arange(n_el) < pipe, a_dp, a_dc)
    polar = np.where(np.arange(n_el) < pipe, ip_dp, ip_dc)

    mass_local = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    stiff_local = np.array([[1.0, -1.0], [-1.0, 1.0]])
    m_u = _assemble(n_el, rho * area * le, mass_local)
    m_t = _assemble(n_el, rho * polar * le, mass_local)
    k_u = _assemble(n_el, e_mod * area / le, stiff_local)
    k_t = _assemble(n_el, g_mod * polar / le, stiff_local)
    fg = np.zeros(n_el + 1)
    w = rho * s["gravity"] * area * le / 2.0
    fg[:-1] += w
    fg[1:] += w

    # K u_S = f_g + f_c with the top node clamped, f_c = [0 ... -f_c 0]^T (SPEC 2).
    rhs = fg.copy()
    rhs[-1] -= reaction
    u_s = np.zeros(n_el + 1)
    u_s[1:] = scipy.linalg.solve(k_u[1:, 1:], rhs[1:], assume_a="pos")

    # K_g(u_S) with theta' = 0: axial EA (3u' + 1.5u'^2), torsional E I_p (u' + 0.5u'^2).
    du = np.diff(u_s) / le
    kg_u = _assemble(n_el, e_mod * area * (3.0 * du + 1.5 * du**2) / le, stiff_local)
    kg_t = _assemble(n_el, e_mod * polar * (du + 0.5 * du**2) / le, stiff_local)
    return FiniteElements(
        elements=n_el,
        element_length=le,
        pipe_elements=pipe,
        gravity_load=fg,
        reaction=reaction,
        static_displacement=u_s,
        axial=Field(m_u, k_u, kg_u),
        torsional=Field(m_t, k_t, kg_t),
    )


def field_modes(mass: np.ndarray, tangent: np.ndarray, rigid: bool):
    """Mass-normalised modes of ``(tangent, mass)`` (``scipy.linalg.eigh``), ``omega`` in rad/s.

    With ``rigid`` the first mode is replaced by the exact rigid mode ``1 / sqrt(1^T M 1)``
    (after checking that the solver found a zero eigenvalue). Each mode is made positive at
    the last node (the bit): a convention only, the reduced model does not depend on it.
    """
    lam, phi = scipy.linalg.eigh(tangent, mass)
    if rigid:
        if abs(lam[0]) > 1e-8 * max(abs(lam[-1]), 1.0):
            raise ValueError(f"expected a rigid-body mode, smallest eigenvalue {lam[0]}")
        phi[:, 0] = 1.0 / math.sqrt(mass.sum())
        lam[0] = 0.0
    elif lam[0] <= 0.0:
        raise ValueError(f"clamped problem not positive definite (eigenvalue {lam[0]})")
    phi = phi * np.where(phi[-1, :] < 0.0, -1.0, 1.0)
    return np.sqrt(np.maximum(lam, 0.0)), phi


def frequencies_hz(p: dict[str, Any], reaction: float) -> dict[str, np.ndarray]:
    """Natural frequencies (Hz) of the prestressed string: SPEC 7's first three rows."""
    fe = finite_elements(p, reaction)
    ax, _ = field_modes(fe.axial.mass, fe.axial.tangent, True)
    tf, _ = field_modes(fe.torsional.mass, fe.torsional.tangent, True)
    tc, _ = field_modes(fe.torsional.mass[1:, 1:], fe.torsional.tangent[1:, 1:], False)
    two_pi = 2.0 * math.pi
    return {
        "free_free_axial": ax / two_pi,
        "free_free_torsional": tf / two_pi,
        "clamped_top_torsional": tc / two_pi,
    }


# ---------------------------------------------------------------------------------------------
# the dynamical model (SPEC 3): reduced (either basis) or full order


@dataclasses.dataclass
class Model:
    """The linear part of the dynamics about the prestressed state and its observations.

    Coordinates: modal ``q`` (reduced) or nodal ``[u_0..u_N | theta DOFs]`` (full order).
    Rows (``bit_u``, ``bit_theta``, ``strain``, ``twist``, ``top``) are dense vectors over
    the coordinates; ``strain`` and ``twist`` are ``u'`` and ``theta'`` of the stress element.
    """

    kind: str  # "reduced" | "full"
    basis: str  # "free-free" | "clamped-top"
    n: int
    omega_top: float  # rad/s
    reaction: float  # N
    load: np.ndarray  # constant load: f_c at the bit, and -C Omega 1_theta (clamped-top)
    v0: np.ndarray  # rigid-motion start
    speed_offset: float  # Omega with the clamped-top basis (total bit speed), else 0
    bit_u: np.ndarray
    bit_theta: np.ndarray
    strain: np.ndarray
    twist: np.ndarray
    top: np.ndarray | None  # constraint row b (free-free), b q = Omega t
    static_bit_displacement: float
    static_strain: float
    alpha: float
    beta: float
    # reduced model
    omega: np.ndarray | None = None  # modal frequencies (rad/s), rigid first
    rigid: int = 0
    gram: np.ndarray | None = None  # Phi^T Phi (for the displacement-norm integral)
    theta_sum: np.ndarray | None = None  # Phi_theta^T 1 (free-free)
    theta_count: float = 0.0
    # full-order model: per field (mass, damping, tangent) dense, and the field sizes
    fields: tuple | None = None


def initial_rate_of_penetration(p: dict[str, Any], omega: float, reaction: float) -> float:
    """``u0 = Z(Omega)^2 (a2 f_c - a1) + a3 Omega Z(Omega)`` (SPEC 3)."""
    b = p["bit_rock"]
    z = omega / math.sqrt(omega**2 + b["regularization"] ** 2)
    return z * z * (b["a2"] * reaction - b["a1"]) + b["a3"] * omega * z


def build_model(p: dict[str, Any], rpm: float, reaction: float) -> Model:
    """The model of ``p["model"]`` at ``rpm`` (rev/min) and ``f_c = reaction`` (N)."""
    fe = finite_elements(p, reaction)
    omega_top = 2.0 * math.pi * rpm / 60.0
    u0 = initial_rate_of_penetration(p, omega_top, reaction)
    alpha, beta = p["damping"]["alpha"], p["damping"]["beta"]
    m = p["model"]
    basis = m["basis"]
    free_free = basis == "free-free"
    nodes = fe.nodes
    e = fe.stress_element
    le = fe.element_length
    u_s = fe.static_displacement
    ax, tor = fe.axial, fe.torsional
    t_off = 0 if free_free else 1  # the torsional DOFs start at node t_off
    mt, kt = tor.mass[t_off:, t_off:], tor.tangent[t_off:, t_off:]
    # g = -C (Omega 1_theta), rows of the free torsional DOFs of the full damping matrix.
    g_theta = -omega_top * tor.damping(alpha, beta).sum(axis=1)[t_off:]
    common = dict(
        basis=basis,
        omega_top=omega_top,
        reaction=reaction,
        speed_offset=0.0 if free_free else omega_top,
        static_bit_displacement=float(u_s[-1]),
        static_strain=float((u_s[e + 1] - u_s[e]) / le),
        alpha=alpha,
        beta=beta,
    )

    if m["kind"] == "full":
        nt = nodes - t_off
        n = nodes + nt

        def unit(i: int) -> np.ndarray:
            r = np.zeros(n)
            r[i] = 1.0
            return r

        def th(node: int) -> int:
            return nodes + node - t_off

        load = np.zeros(n)
        load[nodes - 1] = reaction
        v0 = np.full(n, u0)
        if free_free:
            v0[nodes:] = omega_top
        else:
            load[nodes:] = g_theta
            v0[nodes:] = 0.0
        strain = (unit(e + 1) - unit(e)) / le
        twist = (unit(th(e + 1)) - (unit(th(e)) if e >= t_off else 0.0)) / le
        fields = (
            (ax.mass, ax.damping(alpha, beta), ax.tangent),
            (mt, tor.damping(alpha, beta)[t_off:, t_off:], kt),
        )
        theta_sum = np.zeros(n)
        if free_free:
            theta_sum[nodes:] = 1.0
        return Model(
            kind="full",
            n=n,
            load=load,
            v0=v0,
            bit_u=unit(nodes - 1),
            bit_theta=unit(th(nodes - 1)),
            strain=strain,
            twist=twist,
            top=unit(nodes) if free_free else None,
            fields=fields,
            gram=None,
            theta_sum=theta_sum,
            theta_count=float(nt) if free_free else 0.0,
            **common,
        )

    # reduced model: columns [rigid axial, (rigid torsional), axial elastic, torsional elastic]
    w_ax, phi_ax = field_modes(ax.mass, ax.tangent, True)
    w_t, phi_t = field_modes(mt, kt, free_free)
    na, nt_modes = int(m["axial_modes"]), int(m["torsional_modes"])
    t_first = 1 if free_free else 0
    ax_cols = [0] + list(range(1, na + 1))
    t_cols = ([0] if free_free else []) + list(range(t_first, t_first + nt_modes))
    # order: rigid axial, rigid torsional (free-free), then elastic axial, elastic torsional
    order = [("a", 0)] + ([("t", 0)] if free_free else [])
    order += [("a", j) for j in ax_cols[1:]] + [("t", j) for j in t_cols[t_first:]]
    n = len(order)
    phi_a_full = np.zeros((nodes, n))  # axial nodal values of each column
    phi_t_full = np.zeros((nodes, n))  # torsional nodal values (node 0 = 0 for clamped-top)
    omega = np.zeros(n)
    for c, (f, j) in enumerate(order):
        if f == "a":
            phi_a_full[:, c] = phi_ax[:, j]
            omega[c] = w_ax[j]
        else:
            phi_t_full[t_off:, c] = phi_t[:, j]
            omega[c] = w_t[j]
    rigid = 2 if free_free else 1
    # F = Phi^T (f_c e_bit + g), v0 = Phi^T M v_rigid (the rigid motion lies in the basis).
    load = reaction * phi_a_full[-1]
    if not free_free:
        load = load + phi_t_full[t_off:].T @ g_theta
    v0 = phi_a_full.T @ (ax.mass @ np.full(nodes, u0))
    if free_free:
        v0 += phi_t_full.T @ (tor.mass @ np.full(nodes, omega_top))
    gram = phi_a_full.T @ phi_a_full + phi_t_full.T @ phi_t_full
    theta_sum = phi_t_full.sum(axis=0) if free_free else np.zeros(n)
    return Model(
        kind="reduced",
        n=n,
        load=load,
        v0=v0,
        bit_u=phi_a_full[-1].copy(),
        bit_theta=phi_t_full[-1].copy(),
        strain=(phi_a_full[e + 1] - phi_a_full[e]) / le,
        twist=(phi_t_full[e + 1] - phi_t_full[e]) / le,
        top=phi_t_full[0].copy() if free_free else None,
        omega=omega,
        rigid=rigid,
        gram=gram,
        theta_sum=theta_sum,
        theta_count=float(nodes) if free_free else 0.0,
        **common,
    )


# ---------------------------------------------------------------------------------------------
# random germs (SPEC 4, Appendix A), NumPy generator


def max_dispersion(p: int) -> float:
    return math.sqrt((p + 1) / (p + 5))


def se_plus_germ(p: int, delta: float, rng: np.random.Generator) -> np.ndarray:
    """One realization of the SE+ germ ``G = L^T L`` of size ``p``, dispersion ``delta``."""
    if not (0.0 <= delta < max_dispersion(p)):
        raise ValueError(f"dispersion {delta} outside [0, {max_dispersion(p)}) for p = {p}")
    if delta == 0.0:
        return np.eye(p)
    sigma = delta / math.sqrt(p + 1)
    ell = np.triu(sigma * rng.standard_normal((p, p)), 1)
    # 0-based i: shape (p+1)/(2 delta^2) - i/2 (= (1-j)/2 with the paper's 1-based j)
    shapes = (p + 1) / (2.0 * delta**2) - np.arange(p) / 2.0
    ell[np.diag_indices(p)] = sigma * np.sqrt(2.0 * rng.gamma(shapes, 1.0))
    return ell.T @ ell


@dataclasses.dataclass
class Germs:
    mass: np.ndarray | None = None
    damping: np.ndarray | None = None
    stiffness: np.ndarray | None = None
    bit_rock: np.ndarray | None = None  # 2 x 2


def draw_germs(model: Model, u: dict[str, float], rng: np.random.Generator) -> Germs:
    """Independent germs of one realization (``None`` where the dispersion is 0)."""

    def draw(p: int, d: float):
        return se_plus_germ(p, d, rng) if d > 0.0 else None

    n, rigid = model.n, model.rigid
    structural = model.kind == "reduced"
    if not structural and any(u[k] != 0.0 for k in ("mass", "damping", "stiffness")):
        raise ValueError("structural dispersions need a reduced model")
    return Germs(
        mass=draw(n, u["mass"]) if structural else None,
        damping=draw(n, u["damping"]) if structural else None,
        stiffness=draw(n - rigid, u["stiffness"]) if structural else None,
        bit_rock=draw(2, u["bit_rock"]),
    )


def reduced_matrices(model: Model, germs: Germs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``M_r = L_M^T G_M L_M``, ``C_r = L_C^T G_C L_C``, ``K_r = L_K^T G_K L_K`` (Eq. 27-28):
    ``L_M = I``, ``L_C = diag(sqrt(alpha + beta omega^2))``, ``L_K = [0 | diag(omega_el)]``."""
    n, r = model.n, model.rigid
    w = model.omega
    g_m = np.eye(n) if germs.mass is None else germs.mass
    g_c = np.eye(n) if germs.damping is None else germs.damping
    g_k = np.eye(n - r) if germs.stiffness is None else germs.stiffness
    l_c = np.sqrt(model.alpha + model.beta * w**2)
    l_k = np.zeros((n - r, n))
    l_k[:, r:] = np.diag(w[r:])
    return g_m.copy(), l_c[:, None] * g_c * l_c[None, :], l_k.T @ g_k @ l_k


# ---------------------------------------------------------------------------------------------
# Newmark step operators


def bordered_inverse(s: np.ndarray, b: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """``(H, h)`` with ``a = H r + h c`` the solution of ``S a + b^T lam = r``, ``b a = c``:
    the blocks of the inverse of the bordered (KKT) matrix ``[[S, b^T], [b, 0]]``."""
    n = s.shape[0]
    if b is None:
        return np.linalg.inv(s), np.zeros(n)
    kkt = np.zeros((n + 1, n + 1))
    kkt[:n, :n] = s
    kkt[:n, n] = b
    kkt[n, :n] = b
    inv = np.linalg.inv(kkt)
    return inv[:n, :n].copy(), inv[:n, n].copy()


@dataclasses.dataclass
class DenseStep:
    """``a_lin = a_f + a_t Omega t - A [q~ | v~]`` with ``A`` stored as ``AT = A^T``
    (``2n x n``: row ``j`` is the column of ``x_j``), the bit columns ``g = H P^T`` and the
    consistent initial acceleration."""

    at_matrix: np.ndarray
    af: np.ndarray
    at: np.ndarray
    g: np.ndarray  # 2 x n
    a0_operator: np.ndarray  # H_M (constrained inverse of M)
    c: np.ndarray
    k: np.ndarray


def dense_step(model: Model, m: np.ndarray, c: np.ndarray, k: np.ndarray, dt: float) -> DenseStep:
    bq = NEWMARK_BETA * dt * dt
    s = m + 0.5 * dt * c + bq * k
    h_s, h = bordered_inverse(s, model.top)
    a_q = h_s @ k
    if model.top is not None:
        # b q_{n+1} = Omega t: b a = (Omega t - b q~) / bq
        a_q = a_q + np.outer(h, model.top) / bq
    a = np.hstack([a_q, h_s @ c])
    g = np.vstack([h_s @ model.bit_u, h_s @ model.bit_theta])
    h_m, _ = bordered_inverse(m, model.top)
    return DenseStep(
        at_matrix=np.ascontiguousarray(a.T),
        af=h_s @ model.load,
        at=h / bq,
        g=g,
        a0_operator=h_m,
        c=c,
        k=k,
    )


def tridiagonal(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal and first off-diagonal of a symmetric tridiagonal matrix (checked)."""
    if np.any(np.triu(a, 2)) or not np.array_equal(a, a.T):
        raise ValueError("not a symmetric tridiagonal matrix")
    return np.diag(a).copy(), np.diag(a, 1).copy()
