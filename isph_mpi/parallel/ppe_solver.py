"""The global PPE solve: one distributed PETSc AIJ matrix and KSP (petsc4py; docs/method.md §5).

Each rank hands over its owned CSR rows (:func:`isph_mpi.physics.ppe.assemble_ppe`, already split
into PETSc's diagonal and off-diagonal blocks); the matrix is rebuilt every step (the sparsity
moves with the particles) and solved for the owned pressures (Pa). The KSP has the options prefix
``ppe_``; code defaults (:data:`DEFAULTS`: CG + GAMG on the true residual, warm start from the
last pressure) are set first, then the case file's ``[solver.petsc_options]``, and the command
line wins over both, because options already in PETSc's database (from ``-ppe_...`` arguments)
are never overwritten.

Preconditioner reuse. Building GAMG's hierarchy costs about three times a solve (100k dam break,
2 ranks: 180 ms set-up, 67 ms solve per step). While the particles keep their owners and order
(no migration, see ``Simulation``), the matrix of step n is a good preconditioner for step n+1: we
rebuild it every ``reuse_steps`` steps (option ``-ppe_reuse_steps``, default 10; 1 rebuilds every
step) or when a solve needs more than twice the iterations of the last rebuild. It is still
symmetric positive definite, so CG applies.

Memory. At most two matrices are alive: the one the current preconditioner was built from
(GAMG's finest level holds it) and the step's. Before the step's matrix is made, the KSP lets go
of the last step's (a reset drops the whole hierarchy; a reused preconditioner gets its own
matrix back as the KSP's operator). The step's matrix is the assembler's arrays themselves
(``MatCreateMPIAIJWithSplitArrays``): no copy of the rows exists beside it. PETSc's matrix
products keep data for a numeric redo with the same sparsity, which a set-up from scratch never
does; it is dropped from the hierarchy once built (``MatProductClear``, by ctypes: petsc4py has
no binding). With a reused preconditioner PETSc's share is 510-520 bytes per owned particle on
the 20k dam break, against 720-730 with three matrices alive. Measurements:
docs/notes/ppe_solver.md.

Checkpoints. :meth:`reuse_state` reads the CSR rows back from the matrix behind the current
preconditioner, so that a checkpoint carries the reuse state and a restart on the same ranks
rebuilds exactly the same preconditioner (:meth:`restore`): the restarted run repeats the
uninterrupted one bit for bit, and no copy of the rows (about 400 bytes per fluid particle) is
kept beside the matrix between checkpoints.
"""
from __future__ import annotations


import numpy as np
from petsc4py import PETSc

PREFIX = "ppe_"
DEFAULTS = {
    "ksp_type": "cg",
    "pc_type": "gamg",
    "ksp_rtol": "1e-8",
    "ksp_atol": "1e-6",
    "ksp_max_it": "1000",
    # a warm start can make the initial residual tiny; relative divergence tests then misfire
    "ksp_divtol": "1e30",
    "ksp_initial_guess_nonzero": "true",
    # the tolerance on the true residual |b - A p|, not PETSc's default preconditioned one, whose
    # meaning moves with the preconditioner (rtol 1e-8 left true residuals of 1e-7 on Zhou &
    # Teng); it costs 15.1 iterations instead of 11.6 on the 20k dam break. rtol stays 1e-8: 1e-6
    # moved the Lobovsky p1 peak from 5.4 to 9.7 (docs/notes/ppe_solver.md)
    "ksp_norm_type": "unpreconditioned",
    # GAMG tuned on the 20k dam break (bench, 2 ranks): no aggressive (squared-graph)
    # coarsening on the first level, whose graph product was 40 % of the set-up, and one
    # smoothing sweep per level; with the preconditioner kept 10 steps the solve fell from
    # 0.95 s to 0.62 s per 40 steps (docs/notes/ppe_solver.md)
    "pc_gamg_aggressive_coarsening": "0",
    "mg_levels_ksp_max_it": "1",
}


def _product_clear():
    """``MatProductClear`` from PETSc's library (petsc4py has no binding for it), or None."""
    try:
        import ctypes
        import glob
        import os

        import petsc

        libs = sorted(glob.glob(os.path.join(petsc.get_petsc_dir(), "lib", "libpetsc.so*")), key=len)
        fn = ctypes.CDLL(libs[-1]).MatProductClear
    except (ImportError, OSError, AttributeError, IndexError):
        return None
    fn.argtypes = [ctypes.c_void_p]
    fn.restype = ctypes.c_int
    return lambda mat: fn(mat.handle)


_PRODUCT_CLEAR = _product_clear()


def _global_rows(di, dj, da, oi, oj, oa, row_start):
    """One CSR with global column ids from the split blocks (each row's diagonal block first;
    PETSc's copying constructor sorts a row itself)."""
    m = len(di) - 1
    counts_d, counts_o = np.diff(di), np.diff(oi)
    order = np.argsort(np.concatenate([np.repeat(np.arange(m), counts_d), np.repeat(np.arange(m), counts_o)]),
                       kind="stable")
    indptr = np.concatenate([[0], np.cumsum(counts_d + counts_o)])
    cols = np.concatenate([dj.astype(np.int64) + row_start, oj])[order]
    return indptr, cols, np.concatenate([da, oa])[order]


class PPEFailure(RuntimeError):
    """The PPE solve did not converge (PETSc's converged reason < 0)."""


_COMMAND_LINE = None


def _command_line_keys():
    """PPE options given on the command line (in PETSc's database before our first solver)."""
    global _COMMAND_LINE
    if _COMMAND_LINE is None:
        _COMMAND_LINE = {k[len(PREFIX):] for k in PETSc.Options().getAll() if k.startswith(PREFIX)}
    return _COMMAND_LINE


def _set_options(case_options):
    """Put the PPE's options into PETSc's database: the code defaults, then the case's, except
    those given on the command line."""
    opts = PETSc.Options()
    for key, val in {**DEFAULTS, **{k: str(v).lower() if isinstance(v, bool) else str(v)
                                    for k, v in (case_options or {}).items()}}.items():
        if key not in _command_line_keys():
            opts.setValue(PREFIX + key, val)
    return opts


class OptionsError(ValueError):
    """PETSc refuses the PPE's options (``str(err)`` is one line naming the option)."""


def check_options(case_options):
    """Raise :class:`OptionsError` if PETSc refuses the PPE's options (an unknown KSP or PC type,
    a number that is none), before anything is allocated: a throwaway KSP on this process reads
    them as the solver's will. The message names PETSc's complaint and the option."""
    _set_options(case_options)
    ksp = PETSc.KSP().create(comm=PETSc.COMM_SELF)
    ksp.setOptionsPrefix(PREFIX)
    try:
        ksp.setFromOptions()
    except PETSc.Error as exc:
        PETSc.Options().setValue("options_left", "false")  # no list of unused options at exit
        lines = [ln.strip().removeprefix("[0]").strip() for ln in str(exc).splitlines() if ln.strip()]
        complaint = lines[-1] if lines else str(exc)
        # PETSc names the value it refused, not the option: find the option that holds it
        words = complaint.split()
        held = [k for k, v in PETSc.Options().getAll().items()
                if k.startswith(PREFIX) and str(v) in words]
        key = held[0][len(PREFIX):] if held else None
        where = (f"-{PREFIX}... options" if key is None else
                 f"-{PREFIX}{key}" if key in _command_line_keys() else f"solver.petsc_options.{key}")
        raise OptionsError(f"{where}: PETSc refuses it ({complaint}); give a value PETSc knows "
                           f"(its manual lists the KSP and PC types)") from None
    finally:
        ksp.destroy()


class PPESolver:
    def __init__(self, comm, case_options=None):
        self.comm = comm
        self.from_command_line = _command_line_keys()
        opts = _set_options(case_options)
        self.ksp = PETSc.KSP().create(comm=comm)
        self.ksp.setOptionsPrefix(PREFIX)
        self.ksp.setFromOptions()
        self.iterations = []
        self._n_local = None
        self.reuse_steps = int(opts.getInt(PREFIX + "reuse_steps", 10))
        self._since_setup = None
        self._setup_its = None
        self.setups = 0
        self.fallbacks = 0
        self._fallback = None
        self._A_setup = None  # the matrix the current preconditioner was built from

    def options_used(self):
        """The PETSc options of the PPE actually in effect (for provenance)."""
        opts = PETSc.Options().getAll()
        return {k: v for k, v in sorted(opts.items())}

    def _matrix(self, n_local, rows):
        """The distributed matrix of the owned ``rows``: the assembler's split form
        ``(di, dj, da, oi, oj, oa)`` (:func:`isph_mpi.physics.ppe.assemble_ppe`), whose arrays
        PETSc takes as its storage without a copy (petsc4py keeps them alive with the matrix), or
        a global CSR ``(indptr, cols, vals)`` (a checkpoint's), which PETSc copies."""
        split = len(rows) == 6
        # one reduction: the global size and how many ranks have an off-diagonal entry
        # (petsc4py takes an empty off-diagonal block for "no split" and would read the local
        # columns as global ones, so the split is chosen on all ranks together)
        n_global, with_off = (int(v) for v in self.comm.allreduce(
            np.array([n_local, int(split and len(rows[4]) > 0)], dtype=np.int64)))
        size = ((n_local, n_global), (n_local, n_global))
        if split:
            di, dj, da, oi, oj, oa = rows
            if self.comm.size == 1:
                return PETSc.Mat().createAIJWithArrays(size, (di, dj, da), comm=self.comm)
            if with_off == self.comm.size:
                return PETSc.Mat().createAIJWithArrays(size, ((di, dj, da), (oi, oj, oa)), comm=self.comm)
            rows = _global_rows(di, dj, da, oi, oj, oa, self.comm.exscan(n_local) or 0)
        it = PETSc.IntType
        indptr, cols, vals = rows
        A = PETSc.Mat().createAIJ(size=size, csr=(indptr.astype(it, copy=False), cols.astype(it, copy=False), vals),
                                  comm=self.comm)
        A.assemble()
        return A

    def _fresh(self):
        """Forget the preconditioner: the next solve builds it from its matrix alone (PETSc
        cannot change the local size of a KSP in use, and a reset KSP makes every set-up
        depend only on its matrix, which restarts rely on)."""
        self.ksp.reset()
        self.ksp.setFromOptions()
        self.ksp.getPC().setReusePreconditioner(False)
        if self._A_setup is not None:
            self._A_setup.destroy()
            self._A_setup = None

    def _setup_from(self, A):
        """``A`` is the matrix of the preconditioner built now (a reference kept for
        :meth:`reuse_state` and for the reuse steps). The data that PETSc's matrix products
        keep for a numeric redo (``MatPtAP`` and ``MatMatMult`` with the same sparsity, which a
        set-up from scratch never does) is dropped from the hierarchy's matrices."""
        if self._A_setup is not A:
            if self._A_setup is not None:
                self._A_setup.destroy()
            self._A_setup = A
        pc = self.ksp.getPC()
        if _PRODUCT_CLEAR is not None and pc.getType() == "gamg":
            for level in range(pc.getMGLevels()):
                _PRODUCT_CLEAR(pc.getMGSmoother(level).getOperators()[0])
                if level > 0:
                    _PRODUCT_CLEAR(pc.getMGInterpolation(level))

    def reuse_state(self):
        """Scalars and the owned CSR rows behind the current preconditioner (for a checkpoint),
        read back from its matrix; None when there is none."""
        scalars = {"n_local": self._n_local, "since_setup": self._since_setup, "setup_its": self._setup_its,
                   "last_its": self.iterations[-1] if self.iterations else None,
                   "setups": self.setups, "fallbacks": self.fallbacks}
        csr = None
        if self._A_setup is not None and self._since_setup is not None:
            indptr, cols, vals = self._A_setup.getValuesCSR()
            csr = (np.asarray(indptr, dtype=np.int64), np.asarray(cols), np.asarray(vals))
        return scalars, csr

    def restore(self, scalars, csr=None):
        """Continue from :meth:`reuse_state`: counters, and with ``csr`` (same ranks, same rows)
        the preconditioner rebuilt from the very matrix it was built from before."""
        self.setups, self.fallbacks = scalars["setups"], scalars["fallbacks"]
        if csr is None or scalars["since_setup"] is None:
            return  # a fresh preconditioner at the next solve
        n_local = scalars["n_local"]
        self._fresh()
        A = self._matrix(n_local, csr)
        self.ksp.setOperators(A)
        self.ksp.setUp()
        self._setup_from(A)
        self._n_local = n_local
        self._since_setup, self._setup_its = scalars["since_setup"], scalars["setup_its"]
        if scalars["last_its"] is not None:
            self.iterations.append(scalars["last_its"])

    def solve(self, n_local, rows, rhs, guess, same_ordering=False):
        """Solve ``A p = rhs``; returns the owned pressure, the iteration count and the reason.

        ``rows``: the owned rows, as :meth:`_matrix` takes them. ``same_ordering`` says that
        rows mean the same particles as in the last call, which allows the preconditioner to be
        reused.
        """
        if n_local != self._n_local:
            self._n_local = n_local
            same_ordering = False
        reuse = (same_ordering and self._since_setup is not None and self._since_setup + 1 < self.reuse_steps
                 and self.iterations and self.iterations[-1] <= 2 * max(self._setup_its, 5))
        if reuse:
            # the KSP lets go of the last step's matrix before the new one is made
            self.ksp.setOperators(self._A_setup)
        else:
            self._fresh()
        A = self._matrix(n_local, rows)
        b = A.createVecLeft()
        x = A.createVecRight()
        b.setArray(rhs)
        x.setArray(guess)
        self.ksp.getPC().setReusePreconditioner(bool(reuse))
        self.ksp.setOperators(A)
        self.ksp.solve(b, x)
        reason = self.ksp.getConvergedReason()
        its = self.ksp.getIterationNumber()
        if reason < 0 and reuse:
            # the reused preconditioner no longer fits: rebuild it and solve again
            self._fresh()
            self.ksp.setOperators(A)
            x.setArray(guess)
            self.ksp.solve(b, x)
            reason = self.ksp.getConvergedReason()
            its += self.ksp.getIterationNumber()
            reuse = False
        if not reuse:
            self._setup_from(A)
        if reason < 0:
            # last resort: GMRES with block-Jacobi ILU, which needs neither symmetry nor
            # definiteness (a pocket of water cut off under the slide can make CG + GAMG fail)
            if self._fallback is None:
                self._fallback = PETSc.KSP().create(comm=self.comm)
                self._fallback.setType("gmres")
                self._fallback.getPC().setType("bjacobi")
                rtol, atol, _, max_it = self.ksp.getTolerances()
                self._fallback.setTolerances(rtol=rtol, atol=atol, max_it=max_it)  # honours -ppe_ksp_max_it
                self._fallback.setInitialGuessNonzero(True)
            self._fallback.setOperators(A)
            x.setArray(guess)
            self._fallback.solve(b, x)
            reason = self._fallback.getConvergedReason()
            its += self._fallback.getIterationNumber()
            self._fallback.reset()  # its ILU and its hold on A
            self.fallbacks += 1
        p = x.getArray().copy()
        if A is not self._A_setup:
            A.destroy()  # the KSP's reference keeps it until the next step's
        b.destroy()
        x.destroy()
        self.iterations.append(its)
        if reuse:
            self._since_setup += 1
        else:
            self._since_setup = 0
            self._setup_its = its
            self.setups += 1
        return p, its, reason

    def view(self):
        return self.ksp.getType(), self.ksp.getPC().getType()
