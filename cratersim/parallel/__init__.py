"""Domain decomposition over MPI ranks (mpi4py), with a serial stand-in.

comm.py is the only module that imports mpi4py; decomp.py is pure geometry; engine.py runs
the distributed time loop (halo exchange, migration, gather to the replicated driver state).
"""
