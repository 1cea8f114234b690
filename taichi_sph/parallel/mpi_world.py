"""The MPI world of a run: whether this process was started by an MPI launcher, its
communicator, and the mpi4py module (imported only where a launcher started the process, so a
single process needs no MPI installed)."""

import os
import sys

from taichi_sph.errors import InputError

# environment variables that MPI launchers set in each process they start
_LAUNCHER_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "MPI_LOCALNRANKS",
                       "PMI_RANK", "HYDRA_CONTROL_FD", "MPIEXEC_HOSTNAME")


def launched_by_mpi() -> bool:
    """True when this process was started by mpirun/mpiexec (then mpi4py is needed)."""
    return any(name in os.environ for name in _LAUNCHER_VARIABLES)


def world():
    """MPI.COMM_WORLD when this process is one of several started by an MPI launcher, else
    None (a single process needs no MPI installed)."""
    if not launched_by_mpi():
        return None
    try:
        from mpi4py import MPI
    except ImportError as error:
        raise InputError([f"started by an MPI launcher, but mpi4py cannot be imported ({error}): "
                          "pip install mpi4py (with MPICH or Open MPI installed), or run a "
                          "single process without mpirun"]) from None
    comm = MPI.COMM_WORLD
    if comm.Get_size() == 1:
        return None
    previous = sys.excepthook

    def abort_all(kind, value, traceback):  # an error on one process must not hang the others
        previous(kind, value, traceback)
        sys.stderr.flush()
        comm.Abort(1)
    sys.excepthook = abort_all
    return comm


def mpi():
    """The mpi4py MPI module (for its reduction operations)."""
    from mpi4py import MPI
    return MPI


def processes_on_this_node(comm) -> int:
    """How many processes of `comm` share this node (they share its CPU cores)."""
    node = comm.Split_type(mpi().COMM_TYPE_SHARED)
    count = node.Get_size()
    node.Free()
    return count
