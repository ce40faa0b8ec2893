"""A dropped projectile (projectile.height) against the closed form of a uniformly accelerated
fall: z(t) = z0 - w0 t - g t^2 / 2, v^2 = v0^2 + 2 g (z0 - z), the surface reached after
t = 2 h / (w + w0) at w = sqrt(w0^2 + 2 g h); here a steel ball of ten grain radii (its own
material and size) over a layer of quartz grains on the floor."""
import math

import numpy as np
import pytest

from cratersim.deck import validate
from cratersim.scene import make_simulation, material_names
from cratersim.stages.impact import drop_aim, projectile_fall, projectile_start, touch_level

RG = 1e-3          # grain radius (m)
A = 10 * RG        # the steel ball's radius
G = 9.8
STEEL = dict(density=7800.0, youngs_modulus=2.0e11, poisson_ratio=0.3)
QUARTZ = dict(density=2650.0, youngs_modulus=1.0e9, poisson_ratio=0.17)
DT = 1e-6


def _deck(**projectile):
    pr = dict(radius=A, material="steel", velocity=0.5)
    pr.update(projectile)
    return validate({"box": {"size": [0.03, 0.03, 0.06]},
                     "particles": {"radius": RG, "count": 25, "material": "quartz"},
                     "materials": {"quartz": QUARTZ, "steel": STEEL},
                     "gravity": {"g": G}, "projectile": pr})


def _scene(deck):
    """A 5 x 5 layer of grains resting on the floor, apart, one of them on the impact axis."""
    L = deck.box.size
    cx, cy = 0.5 * L[0], 0.5 * L[1]
    k = np.arange(-2, 3) * 2.4 * RG
    X, Y = np.meshgrid(cx + k, cy + k, indexing="ij")
    pos = np.stack([X.ravel(), Y.ravel(), np.full(X.size, RG)], axis=1)
    rad = np.full(len(pos), RG)
    # the level the ball's lowest point has when it first touches a grain, lowered vertically at
    # the point it aims at: here the top of the grain on the axis
    top = touch_level(pos, rad, A, drop_aim(deck.projectile, G, cx), cy, default=np.nan)
    start, v0 = projectile_start(deck.projectile, top, cx, cy, RG, G)
    pm = material_names(deck).index("steel")
    sim = make_simulation(deck, pos, rad, bodies=[dict(pos=start, vel=v0, radius=A, material=pm)])
    sim.set_dt(DT)
    return sim, top, start, v0, (cx, cy)


def _touching(sim):
    s = sim.state
    k1 = int(s.bstart[1])
    return k1 > 0 and float(np.max(s.bovl[:k1])) > 0.0


def test_the_steel_ball_has_its_own_material_and_size():
    deck = _deck(height=0.01)
    sim, *_ = _scene(deck)
    s = sim.state
    assert s.brad[0] == A
    assert s.bmass[0] == pytest.approx(4.0 / 3.0 * math.pi * A ** 3 * STEEL["density"], rel=1e-14)
    assert sim.tables.rho[int(s.bmat[0])] == STEEL["density"]
    assert np.all(s.mass == pytest.approx(4.0 / 3.0 * math.pi * RG ** 3 * QUARTZ["density"], rel=1e-14))


def test_a_vertical_drop_follows_the_closed_form_and_lands_on_time():
    h, v0 = 0.02, 0.5
    deck = _deck(height=h, velocity=v0)
    sim, top, start, vel0, (cx, cy) = _scene(deck)
    assert top == pytest.approx(2 * RG, rel=1e-14)
    assert start[2] - A == pytest.approx(top + h, abs=1e-15)
    assert start[0] == cx and start[1] == cy and vel0[2] == -v0
    w = math.sqrt(v0 ** 2 + 2.0 * G * h)
    t_fall = 2.0 * h / (w + v0)
    f = projectile_fall(deck.projectile, G)
    assert f["time"] == pytest.approx(t_fall, rel=1e-14) and f["speed"] == pytest.approx(w, rel=1e-14)
    z0 = float(start[2])
    n_fall = int(t_fall / DT)
    # the free flight, in chunks: position and speed of uniform acceleration
    done = 0
    for target in np.linspace(0, n_fall - 5, 6)[1:].astype(int):
        done += sim.advance(int(target) - done)
        t = done * DT
        s = sim.state
        assert not _touching(sim)
        # (to the round-off of some 10^4 steps)
        assert s.bpos[0, 2] == pytest.approx(z0 - v0 * t - 0.5 * G * t * t, rel=1e-10)
        assert s.bvel[0, 2] == pytest.approx(-(v0 + G * t), rel=1e-10)
        vz = float(s.bvel[0, 2])
        assert vz * vz == pytest.approx(v0 ** 2 + 2.0 * G * (z0 - float(s.bpos[0, 2])), rel=1e-10)
        assert s.bpos[0, 0] == cx and s.bvel[0, 0] == 0.0
    # then step by step to the first contact: when its lowest point reaches the grain on the axis
    while not _touching(sim):
        speed_before = float(-sim.state.bvel[0, 2])
        done += sim.advance(1)
        assert done < n_fall + 50, "no contact"
    t_c = done * DT
    # the grains sink into the floor by their static overlap (~1e-8 m), ~1e-8 s of fall
    assert t_fall - 1e-12 <= t_c <= t_fall + DT + 1e-7
    assert speed_before <= w + 1e-9 and w - speed_before <= G * DT * 1.01 + 1e-7 * G
    assert speed_before == pytest.approx(math.sqrt(v0 ** 2 + 2.0 * G * (z0 - float(sim.state.bpos[0, 2]))),
                                         rel=1e-3)


def test_an_oblique_drop_reaches_the_surface_where_the_start_aims():
    """At 30 degrees the ball flies a parabola: x = x0 + U0 sin(theta) t, and when its lowest
    point reaches the surface its centre is at cx - a sin(theta_c), theta_c the angle of its
    velocity there (the undropped start with gap 0 puts it there)."""
    h, v0, th = 0.015, 0.8, math.radians(30.0)
    deck = _deck(height=h, velocity=v0, angle=30.0)
    sim, top, start, vel0, (cx, cy) = _scene(deck)
    u, w0 = v0 * math.sin(th), v0 * math.cos(th)
    w = math.sqrt(w0 ** 2 + 2.0 * G * h)
    t_fall = 2.0 * h / (w + w0)
    th_c = math.atan2(u, w)
    f = projectile_fall(deck.projectile, G)
    assert f["angle"] == pytest.approx(math.degrees(th_c), rel=1e-13)
    assert f["speed"] == pytest.approx(math.hypot(u, w), rel=1e-13)
    assert start[0] + u * t_fall == pytest.approx(cx - A * math.sin(th_c), abs=1e-15)
    n = int(t_fall / DT)
    sim.advance(n)
    t = n * DT
    s = sim.state
    assert s.bpos[0, 0] == pytest.approx(float(start[0]) + u * t, rel=1e-10)
    assert s.bpos[0, 2] == pytest.approx(float(start[2]) - w0 * t - 0.5 * G * t * t, rel=1e-10)
    # its lowest point is within one step's fall of the surface
    assert abs(float(s.bpos[0, 2]) - A - top) < w * DT * 1.01


def test_the_touch_level_of_a_large_ball():
    """A ball wider than the grains first touches the one whose top, seen from its centre line,
    is highest: z_j + sqrt((a + r_j)^2 - rho_j^2) - a, not the highest top within its radius."""
    pos = np.array([[0.0, 0.0, 1e-3], [8e-3, 0.0, 3e-3]])  # a low grain on the axis, a high one beside
    rad = np.array([1e-3, 1e-3])
    want = max(2e-3, 3e-3 + math.sqrt((A + 1e-3) ** 2 - 64e-6) - A)
    assert touch_level(pos, rad, A, 0.0, 0.0, default=np.nan) == pytest.approx(want, rel=1e-14)
    assert want < 4e-3  # below the high grain's top
    assert touch_level(pos, rad, A, 1.0, 1.0, default=-1.0) == -1.0


def test_without_a_height_the_start_is_the_gap_start():
    """projectile.height absent: the lowest point projectile.gap grain radii above the surface,
    moving at projectile.velocity (as before the key existed)."""
    deck = _deck(velocity=300.0, gap=0.1)
    assert deck.projectile.height is None
    start, v = projectile_start(deck.projectile, 0.002, 0.015, 0.015, RG, G)
    assert np.array_equal(start, np.array([0.015, 0.015, 0.002]) - np.array([0.0, 0.0, -1.0]) * (A + 0.1 * RG))
    assert np.array_equal(v, 300.0 * np.array([0.0, 0.0, -1.0]))
    assert projectile_fall(deck.projectile, G) == dict(time=0.0, speed=300.0, angle=0.0, travel=0.0, height=0.0)


@pytest.mark.parametrize("height,words", [(-0.01, ["projectile.height", "greater than or equal to 0"])])
def test_a_negative_height_is_refused(height, words):
    from cratersim.errors import DeckError
    with pytest.raises(DeckError) as e:
        _deck(height=height)
    for w in words:
        assert w in str(e.value)
