"""The one mpi4py importer: the world communicator, or a serial stand-in.

mpi4py is imported only when the process was started by an MPI launcher (mpiexec sets
PMI_SIZE, OMPI_COMM_WORLD_SIZE, ...) with more than one rank; otherwise cratersim runs
serially, unchanged, and never loads MPI.  Started by mpiexec with N > 1 ranks but without
mpi4py, every rank would run the whole job and write the same files: that is refused.
"""
from __future__ import annotations

import os
import sys

def launched_size() -> int:
    """Rank count the launcher announced in the environment (1 if none)."""
    for k in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE"):
        v = os.environ.get(k)
        if v and v.isdigit():
            return int(v)
    return 1


class SerialComm:
    """What the code needs of a communicator, for one process."""
    rank = 0
    size = 1
    mpi = False

    def allreduce_max(self, values):
        return list(values)

    def allgather(self, obj):
        return [obj]

    def alltoall(self, objs):
        return list(objs)

    def exchange(self, sends: dict, recv_sizes: dict):
        return {}

    def barrier(self):
        pass

    def abort(self, code: int):
        sys.exit(code)


class MPIComm:
    mpi = True

    def __init__(self):
        from mpi4py import MPI  # the only import of mpi4py in cratersim
        self.MPI = MPI
        self.c = MPI.COMM_WORLD
        self.rank = self.c.Get_rank()
        self.size = self.c.Get_size()

    def allreduce_max(self, values):
        import numpy as np
        a = np.asarray(values, dtype=np.float64)
        out = np.empty_like(a)
        self.c.Allreduce(a, out, op=self.MPI.MAX)
        return list(out)

    def allgather(self, obj):
        return self.c.allgather(obj)

    def alltoall(self, objs):
        return self.c.alltoall(objs)

    def exchange(self, sends: dict, recv_sizes: dict):
        """Point-to-point float64 buffers: sends {rank: array}, recv_sizes {rank: shape}.

        All receives are posted before any send, so no order of neighbours can deadlock."""
        import numpy as np
        reqs, out = [], {}
        for r, shape in recv_sizes.items():
            buf = np.empty(shape, np.float64)
            out[r] = buf
            reqs.append(self.c.Irecv(buf, source=r, tag=7))
        for r, buf in sends.items():
            reqs.append(self.c.Isend(buf, dest=r, tag=7))
        try:
            self.MPI.Request.Waitall(reqs)
        except self.MPI.Exception as exc:
            raise RuntimeError(f"rank {self.rank}: halo exchange failed ({exc.Get_error_string()}): "
                               f"sent {[(r, b.shape) for r, b in sends.items()]}, expected "
                               f"{list(recv_sizes.items())}") from None
        return out

    def barrier(self):
        self.c.Barrier()

    def abort(self, code: int):
        self.c.Abort(code)


_WORLD = None


def world():
    """The process's communicator (created on first use)."""
    global _WORLD
    if _WORLD is None:
        n = launched_size()
        if n > 1:
            # every rank compiles its kernels itself: no two-process warm start (kernels.precompile)
            os.environ.setdefault("CRATERSIM_PRECOMPILE", "0")
            try:
                import mpi4py  # noqa: F401  (is it installed? MPIComm imports it)
            except ImportError:
                from ..errors import DeckError
                _WORLD = SerialComm()
                raise DeckError(f"started by an MPI launcher with {n} ranks, but mpi4py is not installed: "
                                f"every rank would run the whole job and write the same files. Install it "
                                f"with pip install -e '.[mpi]' (mpi4py and the mpich wheel), or run without mpiexec.")
            _WORLD = MPIComm()
        else:
            _WORLD = SerialComm()
    return _WORLD


def local_ranks() -> int:
    """Ranks of this job on this machine, from the launcher's environment (1 if unknown)."""
    for k in ("MPI_LOCALNRANKS", "OMPI_COMM_WORLD_LOCAL_SIZE", "SLURM_NTASKS_PER_NODE"):
        v = os.environ.get(k)
        if v and v.isdigit():
            return int(v)
    return launched_size()


def set_default_threads():
    """Under mpiexec without NUMBA_NUM_THREADS: threads per rank = cores / ranks on this machine.
    (Oversubscribed Numba thread pools run tens of times slower.)  Call before numba starts."""
    if launched_size() > 1 and "NUMBA_NUM_THREADS" not in os.environ:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        os.environ["NUMBA_NUM_THREADS"] = str(max(1, cores // max(1, local_ranks())))


def rank() -> int:
    """This process's rank without starting MPI when it is not already running."""
    if _WORLD is not None:
        return _WORLD.rank
    for k in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK"):
        v = os.environ.get(k)
        if v and v.isdigit():
            return int(v)
    return 0


def is_writer() -> bool:
    """Rank 0 writes files and draws progress; the other ranks keep the same state silently."""
    return rank() == 0
