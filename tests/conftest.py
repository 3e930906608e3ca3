"""Test set-up shared by the serial and the MPI sessions.

The same tests run as ``python -m pytest tests`` (1 rank) and as
``mpirun -n 2 python -m pytest tests`` (2 ranks). Every assertion in a parallel test is on
values that were reduced over all ranks, so a failure fails every rank instead of hanging one.
Tests that start subprocesses (the command line) are marked ``serial`` and skipped under mpirun:
a rank must never start ``mpirun`` itself.
"""
import os
import shutil
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# experimental data: a copy of ../shared/data (what the tests need) lives in tests/data
DATA = Path(os.environ.get("ISPH_DATA", ROOT / "tests" / "data"))


def _world():
    from mpi4py import MPI

    return MPI.COMM_WORLD


def pytest_configure(config):
    config.addinivalue_line("markers", "serial: runs only in the 1-rank session (starts subprocesses)")
    config.addinivalue_line("markers", "mpi: needs MPI ranks to mean anything")
    rank = _world().Get_rank()
    if _world().Get_size() > 1:
        config.option.basetemp = Path(tempfile.gettempdir()) / f"isph_pytest_{os.getpid()}_r{rank}"
        if rank != 0:
            # only rank 0 reports
            config.option.verbose = -1


def pytest_collection_modifyitems(config, items):
    if _world().Get_size() > 1:
        skip = pytest.mark.skip(reason="serial test: starts subprocesses; run in the 1-rank session")
        for item in items:
            if "serial" in item.keywords:
                item.add_marker(skip)


@pytest.fixture
def comm():
    return _world()


@pytest.fixture
def shared_dir(comm):
    """A temporary folder that all ranks share (for run outputs)."""
    path = tempfile.mkdtemp(prefix="isph_shared_") if comm.Get_rank() == 0 else None
    path = Path(comm.bcast(path, root=0))
    yield path
    comm.Barrier()
    if comm.Get_rank() == 0:
        shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="session", autouse=True)
def _petsc():
    import petsc4py

    petsc4py.init([])
    yield
