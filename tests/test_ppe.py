"""PPE assembly against the formula, symmetry, and a manufactured solution through PETSc."""
import numpy as np
import pytest
from mpi4py import MPI

from isph_mpi.parallel.decomposition import Halo, balanced_cuts, owner_of
from isph_mpi.physics.bundles import Pairs, Particles, PPEInputs, WallResponse
from isph_mpi.physics.kernels import CUBIC_SPLINE, dw, lattice_kernel_sum
from isph_mpi.physics.neighbours import build_pairs
from isph_mpi.physics.ppe import assemble_ppe

RHO0 = 1000.0


def _assemble_all(x, kind, fs, p_surf, neg_src, h, m, grad_p_lag=None, u_star=None, normal=None, dt=1e-3):
    n = len(x)
    ptr, idx, _, pf = build_pairs(x, n, n, h, CUBIC_SPLINE, 0, kind)
    g_minus_a = np.tile([0.0, -9.81], (n, 1))
    col = np.full(n, -1, dtype=np.int64)
    col[kind == 0] = np.arange(int(np.sum(kind == 0)))
    particles = Particles(x, np.zeros((n, 2)) if u_star is None else u_star, np.full(n, m), np.full(n, RHO0), kind,
                          np.zeros((n, 2)) if normal is None else normal)
    resp = WallResponse(g_minus_a, np.zeros(n), np.zeros(n, np.int8), RHO0, dt)
    inputs = PPEInputs(fs, col, p_surf, neg_src, np.zeros((n, 2)) if grad_p_lag is None else grad_p_lag, np.ones(n), 0)
    rows, rhs = assemble_ppe(particles, Pairs(ptr, idx, n, np.zeros(len(idx)), pf), resp, inputs, h)
    di, dj, da, oi, oj, oa = rows
    assert len(oj) == 0 and np.all(oi == 0)  # one rank: every column is this rank's own
    return di, dj, da, rhs


def test_three_particle_matrix_by_hand():
    """Particles 0-1-2 on a line 1 cm apart, h = 1.2 cm; particle 2 is a free-surface particle."""
    h, m = 0.012, 0.1
    x = np.array([[0.0, 0.0], [0.01, 0.0], [0.02, 0.0]])
    kind = np.zeros(3, np.int8)
    fs = np.array([0, 0, 1], np.int8)
    p_surf = np.array([0.0, 0.0, 50.0])
    src = np.array([1.0, 2.0, 0.0])
    indptr, cols, vals, rhs = _assemble_all(x, kind, fs, p_surf, src, h, m)
    A = np.zeros((3, 3))
    for i in range(3):
        A[i, cols[indptr[i]:indptr[i + 1]]] = vals[indptr[i]:indptr[i + 1]]
    eta2 = (0.1 * h) ** 2

    def b(r):  # -m 8/(2 rho0)^2 r W'(r) / (r^2 + eta^2)
        return -m * 8.0 / (2 * RHO0) ** 2 * r * dw(r, h, CUBIC_SPLINE) / (r * r + eta2)

    b1, b2 = b(0.01), b(0.02)
    shift = 1.0 + 1e-6  # the relative diagonal shift that keeps cut-off pockets definite
    expected = np.array([[(b1 + b2) * shift, -b1, 0.0],     # column 2 is Dirichlet: moved to the rhs
                         [-b1, 2 * b1 * shift, 0.0],
                         [0.0, 0.0, 1.0]])
    assert np.allclose(A, expected, rtol=1e-12, atol=0)
    assert np.allclose(rhs, [1.0 + b2 * 50.0, 2.0 + b1 * 50.0, 50.0], rtol=1e-12)
    assert b1 > 0 and b2 > 0


def _tank(dx=0.02, nx=12, ny=10, layers=3):
    """A fluid block on a lattice with wall layers below and at both sides."""
    pts, kind = [], []
    for i in range(-layers, nx + layers):
        for j in range(-layers, ny):
            wall = i < 0 or i >= nx or j < 0
            pts.append(((i + 0.5) * dx, (j + 0.5) * dx))
            kind.append(1 if wall else 0)
    return np.array(pts), np.array(kind, np.int8)


def test_matrix_symmetric_with_walls_and_surface():
    dx = 0.02
    h = 1.3 * dx
    x, kind = _tank(dx)
    rng = np.random.default_rng(0)
    x = x + np.where(kind[:, None] == 0, rng.normal(0, 0.1 * dx, x.shape), 0.0)
    fs = ((kind == 0) & (x[:, 1] > 0.18)).astype(np.int8)
    m = RHO0 / lattice_kernel_sum(dx, h, CUBIC_SPLINE)
    n = len(x)
    indptr, cols, vals, rhs = _assemble_all(x, kind, fs, np.zeros(n), np.zeros(n), h, m)
    n = int(np.sum(kind == 0))  # one row per fluid particle; walls are not unknowns
    assert len(indptr) == n + 1
    A = np.zeros((n, n))
    for i in range(n):
        A[i, cols[indptr[i]:indptr[i + 1]]] = vals[indptr[i]:indptr[i + 1]]
    assert np.allclose(A, A.T, atol=1e-12 * np.abs(A).max())
    assert np.all(np.linalg.eigvalsh(A) > 0)  # SPD: CG applies


def test_manufactured_solution_distributed(comm):
    """p = p0 (1 + x^2 + y^2) on a lattice, Dirichlet on the outer rows, -lap p/rho0 as source:
    the global PETSc solve on any number of ranks recovers p to the discretisation error."""
    from isph_mpi.parallel.ppe_solver import PPESolver

    dx = 0.01
    h = 1.3 * dx
    nx, ny = 60, 30
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5) * dx, indexing="ij")
    x = np.stack([gx.ravel(), gy.ravel()], axis=1)
    p0 = 1000.0
    exact = p0 * (1 + x[:, 0] ** 2 + x[:, 1] ** 2)
    border = (gx.ravel() < 3 * dx) | (gx.ravel() > (nx - 3) * dx) | (gy.ravel() < 3 * dx) | (gy.ravel() > (ny - 3) * dx)
    cuts = balanced_cuts(comm, x[:, 0] if comm.Get_rank() == 0 else x[:0, 0], (0.0, nx * dx))
    mine = owner_of(cuts, x[:, 0]) == comm.Get_rank()
    xo = x[mine]
    n = len(xo)
    row_start = comm.exscan(n) or 0
    col = row_start + np.arange(n, dtype=np.int64)
    fs = border[mine].astype(np.int8)
    halo = Halo(comm, cuts, xo, 2.2 * h)
    hx, hfs, hcol, hex_ = halo.exchange([xo, fs, col, exact[mine]])
    x_all = np.concatenate([xo, hx])
    n_all = len(x_all)
    ptr, idx, _, pf = build_pairs(x_all, n, n_all, h, CUBIC_SPLINE, 0, np.zeros(n_all, np.int8))
    m = RHO0 / lattice_kernel_sum(dx, h, CUBIC_SPLINE)
    neg_src = np.full(n, -4.0 * p0 / RHO0)  # -div(grad p / rho0)
    z = np.zeros((n_all, 2))
    particles = Particles(x_all, z, np.full(n_all, m), np.full(n_all, RHO0), np.zeros(n_all, np.int8), z)
    resp = WallResponse(z, np.zeros(n_all), np.zeros(n_all, np.int8), RHO0, 1e-3)
    inputs = PPEInputs(np.concatenate([fs, hfs]), np.concatenate([col, hcol]), np.concatenate([exact[mine], hex_]),
                       neg_src, z[:n].copy(), np.ones(n), row_start)
    rows, rhs = assemble_ppe(particles, Pairs(ptr, idx, n, np.zeros(len(idx)), pf), resp, inputs, h)
    solver = PPESolver(comm, {"ksp_rtol": 1e-12, "ksp_atol": 1e-12})
    p, its, reason = solver.solve(n, rows, rhs, np.zeros(n))
    assert reason > 0
    err = comm.allreduce(float(np.max(np.abs(p - exact[mine]) / p0)), op=MPI.MAX)
    # the Laplacian is exact up to the eta^2 regularisation and the lattice moments: ~1 %
    variation = (exact.max() - exact.min()) / p0
    assert err < 0.03 * variation, err


def test_split_rows_without_off_diagonal_entries_solve_their_own_blocks():
    """Ranks whose rows couple only among themselves (an empty off-diagonal block, which
    petsc4py cannot take as split arrays): the solver builds the matrix from global columns
    instead, and each rank's block is solved exactly (a 1-D Laplacian with Dirichlet ends)."""
    from isph_mpi.parallel.ppe_solver import PPESolver

    comm = MPI.COMM_WORLD
    n = 7 + comm.Get_rank()
    dense = 2.0 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    di = np.zeros(n + 1, np.int32)
    dj, da = [], []
    for i in range(n):
        nz = np.flatnonzero(dense[i])
        dj += list(nz)
        da += list(dense[i, nz])
        di[i + 1] = len(dj)
    rhs = np.linspace(1.0, 2.0, n) * (1 + comm.Get_rank())
    rows = (di, np.array(dj, np.int32), np.array(da), np.zeros(n + 1, np.int32), np.zeros(0, np.int32),
            np.zeros(0))
    solver = PPESolver(comm, {"ksp_rtol": 1e-12, "ksp_atol": 1e-14})
    p, its, reason = solver.solve(n, rows, rhs, np.zeros(n))
    assert reason > 0
    assert np.allclose(p, np.linalg.solve(dense, rhs), rtol=1e-9, atol=1e-12)


def test_own_tangent_gradient_keeps_the_normal_part_and_takes_the_fluids_tangent():
    """``solver.slide_tangential_gradient = "fluid"``: the extension's gradient is the boundary's
    normal part plus the fluid particle's tangential part; where the fluid's g - a equals the
    boundary's (water at rest in the slide's frame) it is the default extension with lambda = 1."""
    from isph_mpi.physics.ppe import neumann_dp, own_tangent_gradient

    n = np.array([0.6, 0.8])  # unit normal into the fluid
    g0 = np.array([1.5, -9.0])  # the slide's g - a
    f = np.array([-4.0, 2.0])  # the fluid particle's lagged g - a_i
    gx, gy = own_tangent_gradient(g0[0], g0[1], f[0], f[1], n[0], n[1])
    t = np.array([-n[1], n[0]])
    assert np.dot([gx, gy], n) == pytest.approx(np.dot(g0, n), abs=1e-12)
    assert np.dot([gx, gy], t) == pytest.approx(np.dot(f, t), abs=1e-12)
    # a fluid particle i = 0 and a slide particle j = 1 moving together: the two forms agree when
    # the fluid's g - a is the slide's, and differ by rho0 (f - g0)_t . x_ij otherwise
    u = np.array([[0.3, -0.2], [0.3, -0.2]])
    normal = np.array([[0.0, 0.0], n])
    x_ij = np.array([0.004, 0.007])
    for g_fluid, differ in ((g0, False), (f, True)):
        gma = np.array([g_fluid, g0])
        pr = Particles(np.zeros((2, 2)), u, np.ones(2), np.ones(2), np.array([0, 2], np.int8), normal)
        own = neumann_dp(0, 1, x_ij[0], x_ij[1], pr, WallResponse(gma, np.zeros(2), np.array([0, 1], np.int8), RHO0, 1e-3))
        default = neumann_dp(0, 1, x_ij[0], x_ij[1], pr,
                             WallResponse(np.array([g0, g0]), np.zeros(2), np.zeros(2, np.int8), RHO0, 1e-3))
        expected = default + (RHO0 * np.dot((f - g0) - np.dot(f - g0, n) * n, x_ij) if differ else 0.0)
        assert own == pytest.approx(expected, rel=1e-12, abs=1e-9)
