"""The processes of a run, as a `Simulation` sees them: who it is (rank, size), whether the
run is decomposed, and the collective operations the merged outputs and global checks are made
with. `SingleProcess` is the run of one process (every collective is the identity);
parallel/communicator.py's `MPIProcesses` the decomposed one. A Simulation is given one
(warp.sim's split: the model and state do not know how many processes there are)."""
import numpy as np


class SingleProcess:
    """One process holds every particle: the collectives return their argument."""

    rank = 0
    size = 1
    decomposed = False
    is_root = True   # the process that writes the merged outputs

    def concatenate_on_root(self, array: np.ndarray):
        """Every process's `array` concatenated in rank order on process 0 (None elsewhere)."""
        return array

    def sum_on_root(self, array: np.ndarray):
        """The element-wise sum of every process's float64 `array` on process 0 (None elsewhere)."""
        return array

    def sum_everywhere(self, array: np.ndarray) -> np.ndarray:
        """The element-wise sum of every process's float64 `array`, on every process."""
        return np.asarray(array, dtype=np.float64)

    def gather_on_root(self, value) -> list | None:
        """[value of process 0, of process 1, ...] on process 0 (None elsewhere)."""
        return [value]

    def allgather(self, value) -> list:
        """[value of process 0, of process 1, ...] on every process."""
        return [value]

    def broadcast(self, value):
        """Process 0's `value`, on every process."""
        return value

    def allreduce(self, value, op: str):
        """`op` ("sum", "min" or "max") of a number over every process, on every process."""
        return value

    def agree(self, flag: bool) -> bool:
        """True on every process when `flag` is true on any."""
        return bool(flag)
