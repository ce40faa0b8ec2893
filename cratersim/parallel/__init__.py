"""Domain decomposition over MPI ranks (mpi4py), with a serial stand-in.

comm.py is the only module that imports mpi4py; decomp.py is pure geometry; engine.py runs
the distributed time loop (halo exchange, migration, gather to the replicated driver state).
"""


def stepper(sim):
    """What advances sim in a stage: sim itself on one process, under mpiexec an Engine that
    distributes it over the ranks (the stage chooses; solver never names parallel); with
    parallel.reproducible an Engine on one process too, whose results any rank count repeats."""
    from .comm import world
    comm = world()
    if comm.size == 1 and not sim.deck.parallel.reproducible:
        return sim
    from .engine import Engine
    return Engine(sim, comm)
