"""``python -m isph_mpi.potential_flow CASE [--out DIR] ...``: the command that runs the linear
potential-flow reference of a slide case (:mod:`isph_mpi.checks.potential_flow`)."""
import sys

from .checks.potential_flow import main

if __name__ == "__main__":
    sys.exit(main())
