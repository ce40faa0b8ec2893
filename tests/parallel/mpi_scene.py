"""A short scene run on however many ranks the launcher gives (1 without mpiexec).

    python tests/parallel/mpi_scene.py SCENE NSTEPS OUT.npz [exact]
    mpiexec -n 2 python tests/parallel/mpi_scene.py SCENE NSTEPS OUT.npz [exact]

SCENE: pile (grains fall into a pile: many lasting contacts), gas (no gravity, fast grains
bouncing between the walls: many migrations), body (a projectile falls into the pile),
edge (grains exactly on the rank cut, at rest on the floor, one dropped on the middle one),
fail (rank 1 raises: the job must abort, not hang), blowup (the pile with 40 times the
stable dt: the stability guard must stop every rank with one message).  A name ending in
"_roll" (pile_roll, body_roll) is that scene with rolling resistance (contact.rolling_friction
0.3: the rolling springs' histories migrate with the grains), "_coh" (pile_coh, body_coh) with
JKR adhesion (contact.surface_energy 0.3: the contacts' flags migrate, held contacts cross the cut).  Rank 0 saves arrays by particle id.
exact: with parallel.reproducible (one process runs the engine too).
"""
import sys

from cratersim.parallel.comm import set_default_threads

set_default_threads()

import numpy as np  # noqa: E402

from cratersim.deck import validate  # noqa: E402
from cratersim.parallel import stepper
from cratersim.parallel.comm import world
from cratersim.scene import grain_radii, make_simulation, place_grains
from cratersim.physics.tables import build_tables
from cratersim.physics.timestep import time_step

DECK = dict(
    box=dict(size=[0.024, 0.016, 0.04]),
    particles=dict(radius=1.0e-3, count=900, material="sand", seed=5, radius_spread=0.1),
    materials=dict(sand=dict(density=2650.0, youngs_modulus=1.0e7, poisson_ratio=0.2),
                   projectile=dict(density=2700.0, youngs_modulus=1.0e8, poisson_ratio=0.3)),
    contact=dict(restitution=0.5, friction=0.5),
    walls=dict(restitution=0.5, friction=0.5),
    time=dict(end=1.0),
    output=dict(interval=0.01),
    deposit=dict(fall_gap=0.05),
)


def main(scene, nsteps, out, exact=False):
    comm = world()
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in DECK.items()}
    if scene.endswith("_roll"):
        scene = scene[: -len("_roll")]
        data["contact"] = dict(data["contact"], rolling_friction=0.3)
    if scene.endswith("_coh"):
        scene = scene[: -len("_coh")]
        data["contact"] = dict(data["contact"], surface_energy=0.3)
    if scene == "gas":
        data["gravity"] = dict(g=0.0)
        data["particles"] = dict(data["particles"], count=400)
        data["contact"] = dict(restitution=0.95, friction=0.5)
        data["walls"] = dict(restitution=0.95, friction=0.5)
    if exact:
        data["parallel"] = dict(reproducible=True)
    deck = validate(data)
    n = deck.particles.count
    radii = grain_radii(deck, n)
    pos = place_grains(deck, n, radii)
    rng = np.random.default_rng(1)  # by position index, identical on every rank
    vel = rng.normal(0.0, 0.3, (n, 3)) + [0.0, 0.0, -0.5]
    if scene == "gas":
        vel = rng.normal(0.0, 1.0, (n, 3)) * [1.5, 1.5, 0.2]
    if scene == "edge":
        # grains exactly on the rank cut (x = Lx/2): a row on the floor across it, and one
        # dropped onto the grain whose centre lies on the cut
        r = deck.particles.radius
        xs = 0.012 + (np.arange(11) - 5) * 1.99 * r  # slightly pressed together
        pos = np.zeros((12, 3))
        pos[:11, 0] = xs
        pos[:11, 1] = 0.008
        pos[:11, 2] = r
        pos[11] = [0.012, 0.008, 3.2 * r]
        radii = np.full(12, r)
        vel = np.zeros((12, 3))
        vel[11, 2] = -0.3
    bodies = None
    if scene == "body":
        bodies = [dict(pos=[0.012, 0.008, 0.045], vel=[0.5, 0.0, -3.0], radius=3e-3, material=1)]
    tables = build_tables(deck, ["sand", "projectile"])
    sim = make_simulation(deck, pos, radii, vel=vel, tables=tables, bodies=bodies,
                          grid_top=0.06)
    lim = time_step(deck, tables, 0, float(radii.min()), 6.0)
    sim.set_dt(lim.dt * (40.0 if scene == "blowup" else 1.0))
    e0 = sim.energies()
    step = stepper(sim)  # as the stages advance it: an Engine under mpiexec
    done = 0
    chunk = max(1, nsteps // 4)
    while done < nsteps:
        k = min(chunk, nsteps - done)
        step.advance(k)
        done += k
        if scene == "fail" and comm.rank == 1:
            raise RuntimeError("rank 1 fails on purpose")
    e1 = sim.energies()
    eng = step if step is not sim else None
    migrated = sum(comm.allgather(eng.migrated if eng else 0))
    if comm.rank == 0:
        s = sim.state
        extra = {}
        if s.nb:
            extra = dict(bpos=s.bpos.copy(), bvel=s.bvel.copy(), bfrc=s.bfrc.copy(), bomg=s.bomg.copy(),
                         bacc=s.bacc.copy())
        np.savez(out, pos=sim.by_id("pos"), vel=sim.by_id("vel"), omg=sim.by_id("omg"), frc=sim.by_id("frc"),
                 trq=sim.by_id("trq"), acc=sim.by_id("acc"),
                 cpg=sim.contacts_per_grain(), pid=np.sort(s.pid), e0=e0["total"], e1=e1["total"],
                 contacts=e1["contacts"], migrated=migrated,
                 rebuilds=eng.rebuilds if eng else 0, ranks=comm.size, roll=int(s.roll), coh=int(s.coh), **extra)


if __name__ == "__main__":
    import typer

    from cratersim.cli import run_guarded
    try:
        run_guarded(lambda: main(sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:] == ["exact"]))
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
