"""Slab decomposition along x: cuts, migration and halo exchange (mpi4py, buffer interface;
docs/method.md §7).

Rank ``r`` owns the particles with ``cuts[r] <= x < cuts[r+1]`` (``cuts[0] = -inf``,
``cuts[P] = +inf``). Cuts are placed so that each rank owns about the same number of particles
(from a global histogram of x, one ``Allreduce`` of a few thousand integers) and are recut when
the imbalance exceeds a threshold.

Messages are packed contiguous float64 arrays (gids are exact in float64 up to 2**53) sent with
the upper-case ``Alltoallv``; no pickles in the time loop. ``Alltoallv`` serves migration to any
rank (after a recut a particle may move several slabs) and halos that reach past the nearest
neighbour (slabs narrower than the kernel support); with slabs wider than the halo only the two
neighbours get non-zero counts. All ranks take the same code path; with one rank every exchange
is empty.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI

N_BINS = 4096


def balanced_cuts(comm, x_local, x_range, weights=None):
    """Cut positions (P+1,) that split the global particle count evenly along x."""
    size = comm.Get_size()
    cuts = np.empty(size + 1)
    cuts[0], cuts[-1] = -np.inf, np.inf
    if size == 1:
        return cuts
    lo, hi = x_range
    hist_local = np.histogram(x_local, bins=N_BINS, range=(lo, hi), weights=weights)[0].astype(np.float64)
    hist = np.empty_like(hist_local)
    comm.Allreduce(hist_local, hist, op=MPI.SUM)
    cum = np.concatenate([[0.0], np.cumsum(hist)])
    edges = np.linspace(lo, hi, N_BINS + 1)
    total = cum[-1]
    for r in range(1, size):
        target = total * r / size
        k = int(np.searchsorted(cum, target))
        k = min(max(k, 1), N_BINS)
        # linear interpolation inside bin k-1
        c0, c1 = cum[k - 1], cum[k]
        frac = 0.0 if c1 == c0 else (target - c0) / (c1 - c0)
        cuts[r] = edges[k - 1] + frac * (edges[k] - edges[k - 1])
    for r in range(1, size):  # strictly increasing
        cuts[r] = max(cuts[r], cuts[r - 1] + 1e-12) if r > 1 else cuts[r]
    return cuts


def owner_of(cuts, x):
    """Rank that owns each x."""
    return np.searchsorted(cuts[1:-1], x, side="right").astype(np.int64)


def imbalance(comm, n_local):
    """max(n)/mean(n) - 1 over ranks."""
    n_max = comm.allreduce(n_local, op=MPI.MAX)
    n_sum = comm.allreduce(n_local, op=MPI.SUM)
    mean = n_sum / comm.Get_size()
    return 0.0 if mean == 0 else n_max / mean - 1.0


def alltoallv_rows(comm, send, counts):
    """Send rows of the 2-D float64 array ``send`` (ordered by destination, ``counts[r]`` rows to rank r).

    Returns the received rows ordered by source rank, and the received counts.
    """
    size = comm.Get_size()
    width = send.shape[1]
    counts = np.asarray(counts, dtype=np.int64)
    if size == 1:
        return send.copy(), counts.copy()
    rcounts = np.empty(size, dtype=np.int64)
    comm.Alltoall(counts, rcounts)
    sdispl = np.concatenate([[0], np.cumsum(counts)[:-1]])
    rdispl = np.concatenate([[0], np.cumsum(rcounts)[:-1]])
    recv = np.empty((int(rcounts.sum()), width))
    comm.Alltoallv([np.ascontiguousarray(send), (counts * width, sdispl * width), MPI.DOUBLE],
                   [recv, (rcounts * width, rdispl * width), MPI.DOUBLE])
    return recv, rcounts


def pack(fields):
    """Stack 1-D and 2-D arrays column-wise into one float64 array."""
    cols = [f.reshape(len(f), 1 if f.ndim == 1 else f.shape[1]).astype(np.float64, copy=False) for f in fields]
    return np.concatenate(cols, axis=1) if cols else np.zeros((0, 0))


def unpack(buf, templates):
    """Split a packed array back into arrays shaped and typed like ``templates``."""
    out = []
    c = 0
    for t in templates:
        w = 1 if t.ndim == 1 else t.shape[1]
        a = buf[:, c:c + w]
        a = a.reshape(len(buf)) if t.ndim == 1 else a.reshape(len(buf), w)
        out.append(np.ascontiguousarray(a).astype(t.dtype, copy=False))
        c += w
    return out


def migrate(comm, cuts, x, fields):
    """Send every owned particle to the rank that owns its x. ``fields`` includes x itself.

    Returns the new owned fields (same order as ``fields``), sorted by gid-independent
    arrival order (by source rank).
    """
    dest = owner_of(cuts, x[:, 0])
    order = np.argsort(dest, kind="stable")
    counts = np.bincount(dest, minlength=comm.Get_size())
    buf = pack([f[order] for f in fields])
    recv, _ = alltoallv_rows(comm, buf, counts)
    return unpack(recv, fields)


class Halo:
    """The halo of one step: which owned particles go to which rank, in which order.

    Built once per step from the owned positions; :meth:`exchange` then sends any per-particle
    field in the same order, so halo arrays line up with the ``x`` halo.
    """

    def __init__(self, comm, cuts, x_owned, width):
        self.comm = comm
        size, rank = comm.Get_size(), comm.Get_rank()
        lo = cuts[:-1] - width
        hi = cuts[1:] + width
        idx, counts = [], np.zeros(size, dtype=np.int64)
        xs = x_owned[:, 0]
        for r in range(size):
            if r == rank:
                continue
            if hi[r] <= cuts[rank] or lo[r] >= cuts[rank + 1]:
                continue  # slab r's halo region does not reach ours
            sel = np.flatnonzero((xs >= lo[r]) & (xs < hi[r]))
            idx.append(sel)
            counts[r] = len(sel)
        self.send_idx = np.concatenate(idx) if idx else np.zeros(0, dtype=np.int64)
        self.send_counts = counts
        if size > 1:
            self.recv_counts = np.empty(size, dtype=np.int64)
            comm.Alltoall(counts, self.recv_counts)
        else:
            self.recv_counts = np.zeros(1, dtype=np.int64)
        self.n_halo = int(self.recv_counts.sum())
        self._sdispl = np.concatenate([[0], np.cumsum(self.send_counts)[:-1]])
        self._rdispl = np.concatenate([[0], np.cumsum(self.recv_counts)[:-1]])

    def exchange(self, fields):
        """Halo values of owned ``fields`` (list of arrays with the owned length first)."""
        if self.comm.Get_size() == 1:
            return [f[:0].copy() for f in fields]
        buf = pack([f[self.send_idx] for f in fields])
        width = buf.shape[1]
        recv = np.empty((self.n_halo, width))
        self.comm.Alltoallv([buf, (self.send_counts * width, self._sdispl * width), MPI.DOUBLE],
                            [recv, (self.recv_counts * width, self._rdispl * width), MPI.DOUBLE])
        return unpack(recv, fields)
