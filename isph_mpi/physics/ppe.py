"""Pressure Poisson equation: sources and assembly of the owned matrix rows.

The PPE of the projection step (Cummins & Rudman 1999; Shao & Lo 2003) is

    div( grad p / rho ) = S_i

discretised with the Laplacian of Cummins & Rudman (1999, eq. 42) / Shao & Lo (2003, eq. 19):

    div(grad p / rho)_i ~= sum_j m_j 8/(rho_i+rho_j)^2 (p_i - p_j) (x_ij . grad_i W_ij)/(r_ij^2 + eta^2)

We assemble ``-div(grad p/rho)``: with ``b_ij = -m_j 8 (x_ij . grad_i W_ij) / ((rho_i+rho_j)^2 (r_ij^2+eta^2)) >= 0``
row i reads ``sum_j b_ij (p_i - p_j) = -S_i``. With equal masses ``b_ij = b_ji``; free-surface
rows are Dirichlet (identity) and their columns are moved to the right-hand side, so the matrix
stays symmetric positive definite (CG + GAMG).

Row kinds
---------
* interior fluid: the source. ``-S_i`` is
  - density-invariant (``DI``):  (rho*_i - rho0) / (rho0 dt^2)
  - divergence-free (``DF``):   -div u*_i / dt
  - blend: (1 - alpha) DF + alpha DI.
* free-surface fluid: ``p_i = p_surface_i`` (Dirichlet).
* wall/slide particles with a fluid neighbour ("active"): the same Laplacian applied to the
  hydrostatic remainder ``p - rho0 (g - a_i) . x`` vanishes, i.e.
  ``sum_j b_ij (p_i - p_j) = sum_j b_ij rho0 (g - a_i) . x_ij``. This imposes
  ``dp/dn = rho0 (g - a) . n`` on the wall (DESIGN.md section 3) through the wall layers, in
  symmetric form.
* inactive wall particles: ``p_i = 0`` (identity row), never coupled to anything.
"""
import numba as nb
import numpy as np

from .kernels import dw

SOURCE_IDS = {"density_invariant": 0, "divergence_free": 1, "blend": 2}


@nb.njit(cache=True)
def ppe_rhs_source(rho, div_u, kind, n_local, rho0, dt, source, alpha):
    """Negative PPE source ``-S_i`` for owned fluid particles (zero elsewhere)."""
    out = np.zeros(n_local)
    for i in range(n_local):
        if kind[i] != 0:
            continue
        di = (rho[i] - rho0) / (rho0 * dt * dt)
        df = -div_u[i] / dt
        if source == 0:
            out[i] = di
        elif source == 1:
            out[i] = df
        else:
            out[i] = (1.0 - alpha) * df + alpha * di
    return out


@nb.njit(cache=True)
def active_walls(kind, nbr_ptr, nbr_idx, n_local):
    """1 for owned wall/slide particles with a fluid neighbour, else 0; fluid gets 1."""
    out = np.zeros(n_local, dtype=np.int8)
    for i in range(n_local):
        if kind[i] == 0:
            out[i] = 1
            continue
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            if kind[nbr_idx[k]] == 0:
                out[i] = 1
                break
    return out


@nb.njit(cache=True)
def assemble_ppe(x, m, rho, kind, fs, active, col, p_surface, neg_source, g_minus_a,
                 nbr_ptr, nbr_idx, n_local, h, kernel, rho0):
    """Owned CSR rows of the PPE matrix with global (PETSc) column ids, sorted per row.

    Parameters
    ----------
    x : (n, 2) positions (owned + halo); m, rho : (n,) mass and density (rho0 on walls).
    kind, fs, active : (n,) int8 particle kind, free-surface flag, PPE-active flag.
    col : (n,) int64 global PETSc row of each particle (owned and halo).
    p_surface : (n,) Dirichlet pressure of free-surface particles.
    neg_source : (n_local,) ``-S_i`` for fluid rows.
    g_minus_a : (n, 2) ``g - a`` of each wall particle (m/s^2).

    Returns
    -------
    indptr (n_local+1,), cols (nnz,), vals (nnz,), rhs (n_local,)
    """
    eta2 = (0.1 * h) ** 2
    # upper bound on nnz: every neighbour
    indptr = np.zeros(n_local + 1, dtype=np.int64)
    cols = np.empty(nbr_ptr[n_local], dtype=np.int64)
    vals = np.empty(nbr_ptr[n_local])
    rhs = np.zeros(n_local)
    nnz = 0
    for i in range(n_local):
        start = nnz
        dirichlet = (kind[i] == 0 and fs[i] == 1) or active[i] == 0
        if dirichlet:
            cols[nnz] = col[i]
            vals[nnz] = 1.0
            nnz += 1
            rhs[i] = p_surface[i] if kind[i] == 0 else 0.0
            indptr[i + 1] = nnz
            continue
        cols[nnz] = col[i]
        vals[nnz] = 0.0
        diag = nnz
        nnz += 1
        r = 0.0
        wall_row = kind[i] != 0
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]
            if j == i or active[j] == 0:
                continue
            x_ij = x[i, 0] - x[j, 0]
            y_ij = x[i, 1] - x[j, 1]
            r2_ij = x_ij * x_ij + y_ij * y_ij
            r_ij = np.sqrt(r2_ij)
            rr = rho[i] + rho[j]
            b = -m[j] * 8.0 * r_ij * dw(r_ij, h, kernel) / (rr * rr * (r2_ij + eta2))
            if b == 0.0:
                continue
            vals[diag] += b
            if wall_row:
                r += b * rho0 * (g_minus_a[i, 0] * x_ij + g_minus_a[i, 1] * y_ij)
            if kind[j] == 0 and fs[j] == 1:
                r += b * p_surface[j]
            else:
                cols[nnz] = col[j]
                vals[nnz] = -b
                nnz += 1
        if not wall_row:
            r += neg_source[i]
        rhs[i] = r
        # insertion sort of the row by column id (PETSc's CSR preallocation wants sorted rows)
        for a in range(start + 1, nnz):
            c = cols[a]
            v = vals[a]
            b2 = a - 1
            while b2 >= start and cols[b2] > c:
                cols[b2 + 1] = cols[b2]
                vals[b2 + 1] = vals[b2]
                b2 -= 1
            cols[b2 + 1] = c
            vals[b2 + 1] = v
        indptr[i + 1] = nnz
    return indptr, cols[:nnz].copy(), vals[:nnz].copy(), rhs


@nb.njit(cache=True)
def surface_pressure(normal, acc, fs, kind, n_local, rho0, depth):
    """Dirichlet pressure of free-surface particles: ``max(0, -rho0 depth (g - a) . n)`` with ``g - a``
    passed as ``acc`` (the particle's last net acceleration minus gravity, reversed sign), ``n`` the
    outward normal and ``depth`` the distance of the particle below the kinematic surface (dx/2)."""
    out = np.zeros(n_local)
    for i in range(n_local):
        if kind[i] == 0 and fs[i] == 1:
            val = -rho0 * depth * (acc[i, 0] * normal[i, 0] + acc[i, 1] * normal[i, 1])
            out[i] = max(0.0, val)
    return out
