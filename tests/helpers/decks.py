"""The tests' small decks as TOML text, in one place (the physics scenes build theirs in code:
scenes.make_deck)."""

TINY_BED = """
[box]
size = [0.012, 0.012, 0.03]
[particles]
radius = 1.0e-3
count = 200
material = "quartz"
seed = 3
[materials.quartz]
density = 2650.0
youngs_modulus = 1.0e9
poisson_ratio = 0.17
[materials.projectile]
density = 2700.0
youngs_modulus = 7.0e10
poisson_ratio = 0.33
[time]
end = 0.08
[output]
interval = 0.01
checkpoint_wall = 0
[deposit]
youngs_modulus = 1.0e8
ramp_stages = 2
ramp_stage_time = 0.004
settle_speed = 0.02
"""

#: the deck the bad-input tests of tests/cli/test_cli.py patch, one key at a time
BAD_DECK_BASE = """
[box]
size = [0.02, 0.02, 0.05]
[particles]
radius = 1.0e-3
count = 100
material = "quartz"
[materials.quartz]
density = 2650.0
youngs_modulus = 1.0e9
poisson_ratio = 0.17
"""

#: a 300-grain bed with friction, deposited serially and on 2 ranks (tests/parallel/test_mpi.py)
MPI_BED = """
[box]
size = [0.016, 0.012, 0.03]
[particles]
radius = 1.0e-3
count = 300
material = "quartz"
seed = 3
[materials.quartz]
density = 2650.0
youngs_modulus = 1.0e8
poisson_ratio = 0.17
[contact]
friction = 0.5
[time]
end = 0.012
[output]
interval = 0.003
checkpoint_wall = 0
[deposit]
method = "fall"
ramp_stages = 1
"""
