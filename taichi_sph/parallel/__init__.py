"""Domain-decomposed runs over MPI (docs/parallel.md): the MPI world (`mpi_world`), recursive
coordinate bisection (`decomposition`), the exchange (`messages`, `exchange_kernels`), the
process's part of a run (`distributed.DistributedSimulation`), its state I/O and collectives
(`process_state`) and per-process outputs (`process_output`)."""
