"""Stability of an equilibrium: the smallest eigenvalue of the mass-normalised tangent stiffness.

An equilibrium is stable when the tangent stiffness K (the exact Hessian of the rod energy over the free
degrees of freedom) is positive definite. Its eigenvalues are read as the squared circular frequencies
of small vibrations about the equilibrium: K φ = ω² M φ with the lumped masses M of the bars (ρ A l / 2 on
each end node, ρ (I_n + I_g) l on a twist angle), i.e. the eigenvalues of A = M^-½ K M^-½, in 1/s². The
user reads the first frequency f = sign(ω²) √|ω²| / 2π, Hz (negative: imaginary, the equilibrium is
unstable). A is positive definite when ω²_min > tol = max(1e-12 max(diag A), floor): the first term is
the round-off of the Hessian (an exact mechanism gives |ω²| ~ 1e-16 max(diag A)); the floor is what the
out-of-balance forces of an approximate equilibrium can fake: relax passes residual / (l0_min m_median)
(a zero-energy mode, e.g. a clamped elastica turning about its chord, reads ω² ~ that much).

The smallest eigenvalue is found by shift-invert Lanczos (scipy eigsh) below every eigenvalue: the
shift σ is lowered until the LDLᵀ factors of A - σI have no negative pivot (Sylvester's law of
inertia: then no eigenvalue lies below σ), and the eigenvalue nearest σ is the smallest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["Stability", "tangent_stability", "RTOL"]

#: positive-definiteness threshold, relative to the largest diagonal term of the mass-normalised stiffness
RTOL = 1e-12


@dataclass
class Stability:
    """Smallest eigenvalue of M^-½ K M^-½ and its mode.

    Attributes:
        min_eigenvalue: ω²_min, 1/s².
        tolerance: ω² under which the stiffness is not positive definite, 1/s².
        mode: (m,) float — the eigenvector as a displacement (M^-½ φ) of the m DOFs, largest entry ±1.
    """

    min_eigenvalue: float
    tolerance: float
    mode: np.ndarray

    @property
    def stable(self) -> bool:
        return self.min_eigenvalue > self.tolerance

    @property
    def frequency(self) -> float:
        """First natural frequency, Hz (negative: imaginary, unstable)."""
        return frequency(self.min_eigenvalue)


def frequency(omega2: float) -> float:
    """sign(ω²) √|ω²| / 2π, Hz, of an eigenvalue ω² in 1/s²."""
    return math.copysign(math.sqrt(abs(omega2)), omega2) / (2 * math.pi)


def _negative_pivots(A: sp.csc_matrix):
    """(number of negative eigenvalues of A, LU) from a symmetric LDLᵀ-like factorisation, or (None, None)
    when SuperLU had to pivot (the pivots then tell nothing) or A is singular."""
    try:
        lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError:
        return None, None
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return None, None
    return int(np.sum(lu.U.diagonal() < 0)), lu


def tangent_stability(K: sp.spmatrix, mass: np.ndarray, rtol: float = RTOL, floor: float = 0.0) -> Stability:
    """Smallest eigenvalue of K φ = ω² M φ.

    Args:
        K: (m, m) symmetric tangent stiffness of the free DOFs (N/m, N, N·m per unit DOF).
        mass: (m,) float > 0 — lumped mass (kg) or rotary inertia (kg·m²) of each DOF.
        rtol: positive-definiteness threshold relative to max(diag M^-½ K M^-½).
        floor: smallest threshold, 1/s².
    """
    s = 1.0 / np.sqrt(np.asarray(mass, dtype=float))
    A = (sp.diags(s) @ sp.csr_matrix(K) @ sp.diags(s)).tocsc()
    A = 0.5 * (A + A.T)
    m = A.shape[0]
    scale = float(np.abs(A.diagonal()).max()) if m else 0.0
    tol = max(rtol * scale, float(floor), 1e-300)
    if m <= 24:  # small: dense
        w, V = np.linalg.eigh(A.toarray())
        lam, phi = float(w[0]), V[:, 0]
    else:
        eye = sp.identity(m, format="csc")
        sigma, lu = -tol, None
        for _ in range(60):  # lower the shift until no eigenvalue is below it
            neg, lu = _negative_pivots((A - sigma * eye).tocsc())
            if neg == 0:
                break
            sigma = 10.0 * sigma if neg is not None else 1.5 * sigma
        op = spla.LinearOperator((m, m), matvec=lu.solve, dtype=float) if lu is not None else None
        v0 = np.random.default_rng(0).standard_normal(m)
        w, V = spla.eigsh(A, k=1, sigma=sigma, which="LM", OPinv=op, v0=v0, tol=1e-12, maxiter=100 * m,
                          ncv=min(m - 1, 24))
        lam, phi = float(w[0]), V[:, 0]
    u = s * phi
    big = np.abs(u).max()
    return Stability(min_eigenvalue=lam, tolerance=tol, mode=u / big if big > 0 else u)
