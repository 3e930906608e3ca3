"""The global PPE solve: one distributed PETSc AIJ matrix and KSP (petsc4py).

Each rank hands over its owned CSR rows with global column ids; the matrix is rebuilt every
step (the sparsity moves with the particles). The KSP has the options prefix ``ppe_``; code
defaults (CG + GAMG, warm start from the last pressure) are set first, then the case file's
``[solver.petsc_options]``, and the command line wins over both, because options already in
PETSc's database (from ``-ppe_...`` arguments) are never overwritten.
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
    "ksp_initial_guess_nonzero": "true",
}


class PPEFailure(RuntimeError):
    """The PPE solve did not converge (PETSc's converged reason < 0)."""


class PPESolver:
    def __init__(self, comm, case_options=None):
        self.comm = comm
        opts = PETSc.Options()
        self.from_command_line = {k[len(PREFIX):] for k in opts.getAll() if k.startswith(PREFIX)}
        for key, val in {**DEFAULTS, **{k: str(v).lower() if isinstance(v, bool) else str(v)
                                        for k, v in (case_options or {}).items()}}.items():
            if key not in self.from_command_line:
                opts.setValue(PREFIX + key, val)
        self.ksp = PETSc.KSP().create(comm=comm)
        self.ksp.setOptionsPrefix(PREFIX)
        self.ksp.setFromOptions()
        self.iterations = []
        self._x = None
        self._b = None

    def options_used(self):
        """The PETSc options of the PPE actually in effect (for provenance)."""
        opts = PETSc.Options().getAll()
        return {k: v for k, v in sorted(opts.items())}

    def solve(self, n_local, indptr, cols, vals, rhs, guess):
        """Solve ``A p = rhs``; returns the owned pressure, the iteration count and the reason."""
        n_global = self.comm.allreduce(n_local)
        it = PETSc.IntType
        A = PETSc.Mat().createAIJ(size=((n_local, n_global), (n_local, n_global)),
                                  csr=(indptr.astype(it), cols.astype(it), vals), comm=self.comm)
        A.assemble()
        b = A.createVecLeft()
        x = A.createVecRight()
        b.setArray(rhs)
        x.setArray(guess)
        self.ksp.setOperators(A)
        self.ksp.solve(b, x)
        reason = self.ksp.getConvergedReason()
        its = self.ksp.getIterationNumber()
        p = x.getArray().copy()
        A.destroy()
        b.destroy()
        x.destroy()
        self.iterations.append(its)
        return p, its, reason

    def view(self):
        return self.ksp.getType(), self.ksp.getPC().getType()
