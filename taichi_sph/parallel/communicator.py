"""The processes of a decomposed run (parallel/distributed.py): solver/communicator.py's
interface over an mpi4py communicator."""
import numpy as np

from taichi_sph.parallel.mpi_world import mpi


class MPIProcesses:
    """Collective operations over `comm` (every process calls each one, in the same order)."""

    decomposed = True

    def __init__(self, comm):
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        self.is_root = self.rank == 0

    def concatenate_on_root(self, array: np.ndarray):
        """Every process's `array` (same dtype and trailing shape everywhere) concatenated in
        rank order on process 0, None elsewhere: one MPI Gatherv of the raw values."""
        array = np.ascontiguousarray(array)
        counts = self.comm.gather(len(array), root=0)
        if self.rank != 0:
            self.comm.Gatherv(array, None, root=0)
            return None
        merged = np.empty((sum(counts),) + array.shape[1:], dtype=array.dtype)
        width = int(np.prod(array.shape[1:], dtype=np.int64))
        self.comm.Gatherv(array, (merged, [c * width for c in counts]), root=0)
        return merged

    def sum_on_root(self, array: np.ndarray):
        array = np.ascontiguousarray(array, dtype=np.float64)
        total = np.empty_like(array) if self.rank == 0 else None
        self.comm.Reduce(array, total, op=mpi().SUM, root=0)
        return total

    def sum_everywhere(self, array: np.ndarray) -> np.ndarray:
        array = np.ascontiguousarray(array, dtype=np.float64)
        total = np.empty_like(array)
        self.comm.Allreduce(array, total, op=mpi().SUM)
        return total

    def gather_on_root(self, value):
        return self.comm.gather(value, root=0)

    def allgather(self, value) -> list:
        return self.comm.allgather(value)

    def broadcast(self, value):
        return self.comm.bcast(value, root=0)

    def allreduce(self, value, op: str):
        ops = mpi()
        return self.comm.allreduce(value, op={"sum": ops.SUM, "min": ops.MIN, "max": ops.MAX}[op])

    def agree(self, flag: bool) -> bool:
        return bool(self.comm.allreduce(bool(flag), op=mpi().LOR))
