"""mpi_scene.py's "body" scene (a projectile falls into a pile of grains) with the adaptive time
step on (kernels.DT_*), run on however many ranks the launcher gives; rank 0 saves the state by
particle id and the dt sequence: [(step, dt)] after every change.

    python tests/parallel/mpi_adaptive_scene.py NSTEPS OUT.npz
    mpiexec -n 2 python tests/parallel/mpi_adaptive_scene.py NSTEPS OUT.npz
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import mpi_scene  # noqa: E402  (sets the default threads)

import numpy as np  # noqa: E402

from cratersim.deck import validate  # noqa: E402
from cratersim.parallel import stepper  # noqa: E402
from cratersim.parallel.comm import world  # noqa: E402
from cratersim.scene import grain_radii, make_simulation, place_grains  # noqa: E402
from cratersim.physics.tables import build_tables  # noqa: E402
from cratersim.physics.timestep import adaptive_limits, time_step  # noqa: E402


def main(nsteps, out):
    comm = world()
    deck = validate(mpi_scene.DECK)
    n = deck.particles.count
    radii = grain_radii(deck, n)
    pos = place_grains(deck, n, radii)
    rng = np.random.default_rng(1)
    vel = rng.normal(0.0, 0.3, (n, 3)) + [0.0, 0.0, -0.5]
    body = (3e-3, 4.0 / 3.0 * np.pi * 3e-3 ** 3 * 2700.0, 1)
    bodies = [dict(pos=[0.012, 0.008, 0.045], vel=[0.5, 0.0, -3.0], radius=body[0], material=body[2])]
    tables = build_tables(deck, ["sand", "projectile"])
    sim = make_simulation(deck, pos, radii, vel=vel, tables=tables, bodies=bodies, grid_top=0.06)
    sim.set_dt(time_step(deck, tables, 0, float(radii.min()), 6.0, body=body).dt)
    sim.set_adaptive(adaptive_limits(deck, tables, 0, float(radii.min()), body=body))
    seq = []
    step = stepper(sim)  # as the stages advance it: an Engine under mpiexec
    while sim.step < nsteps:
        dt = sim.dt
        step.advance(min(nsteps // 4, nsteps - sim.step))
        if sim.dt != dt:
            seq.append((sim.step, sim.dt))
    e1 = sim.energies()
    if comm.rank == 0:
        s = sim.state
        np.savez(out, pos=sim.by_id("pos"), vel=sim.by_id("vel"), seq=np.array(seq), steps=sim.step,
                 time=sim.time, bpos=s.bpos.copy(), contacts=e1["contacts"], ranks=comm.size)


if __name__ == "__main__":
    import typer

    from cratersim.cli import run_guarded
    try:
        run_guarded(lambda: main(int(sys.argv[1]), sys.argv[2]))
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
