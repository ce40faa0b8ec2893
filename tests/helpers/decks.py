"""Small decks shared by the tests."""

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
