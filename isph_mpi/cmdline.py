"""Command-line helpers shared by ``python -m isph_mpi``, its sub-commands and the scripts in
``postprocess/``: exit codes, the one-line error, the one-line argparse and the split of PETSc
options from ours. No MPI, no PETSc: the serial ``validate`` driver and the scripts use it too."""
from __future__ import annotations

import argparse
import sys

EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 3


def fail(label, message, code=EXIT_BAD_INPUT, rank=0):
    """End with ``label: error: message`` on stderr (from rank 0 only) and exit status ``code``:
    the one answer to bad input of the command line, ``validate`` and the post-processing
    scripts."""
    if rank == 0:
        print(f"{label}: error: {message}", file=sys.stderr)
    sys.exit(code)


class OneLineParser(argparse.ArgumentParser):
    """argparse with a usage error as one line (:func:`fail`, from rank 0) and exit status 2, not
    a usage block from every rank. ``label`` starts the line."""

    rank = 0
    label = "isph_mpi"

    def error(self, message):
        fail(self.label, f"{message}; see {self.prog} --help", rank=self.rank)


def split_petsc_options(argv):
    """Split argv into our arguments and PETSc options (``-name [value]`` with a single dash)."""
    ours, petsc = [], []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a.startswith("-") and not a.startswith("--") and len(a) > 2 and not is_number(a):
            petsc.append(a)
            if i + 1 < len(argv) and (not argv[i + 1].startswith("-") or is_number(argv[i + 1])):
                petsc.append(argv[i + 1])
                i += 1
        else:
            ours.append(a)
        i += 1
    return ours, petsc


def is_number(s):
    """True if ``s`` reads as a float (a negative number is a value, not a PETSc option)."""
    try:
        float(s)
        return True
    except ValueError:
        return False
