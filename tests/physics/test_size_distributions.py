"""particles.distribution: the radii drawn per grain id against the distributions' closed forms
(truncated lognormal moments, sieve mass fractions), the default uniform spread unchanged, and
the deck's refusals naming the key and what is allowed."""
import math
from statistics import NormalDist

import numpy as np
import pytest

from cratersim.deck import validate
from cratersim.errors import DeckError
from cratersim.scene import grain_radii, uniform

MAT = {"grain": {"density": 2500.0, "youngs_modulus": 1e8, "poisson_ratio": 0.25}}


def _deck(**particles):
    p = {"count": 1000, "seed": 3}
    p.update(particles)
    return validate({"box": {"size": [0.2, 0.2, 0.2]}, "particles": p, "materials": MAT})


def test_uniform_is_the_default_and_draws_as_before():
    """No distribution key: r (1 + s (2 u - 1)) with u from (seed, id, stream 0), bit for bit."""
    d = _deck(radius=1e-3, radius_spread=0.1)
    assert d.particles.distribution == "uniform"
    n = 5000
    want = 1e-3 * (1.0 + 0.1 * (2.0 * uniform(3, np.arange(n), 0) - 1.0))
    got = grain_radii(d, n)
    assert np.array_equal(got, want)
    assert np.array_equal(grain_radii(_deck(radius=1e-3, radius_spread=0.1, distribution="uniform"), n), want)
    assert np.array_equal(grain_radii(_deck(radius=1e-3), 10), np.full(10, 1e-3))


def test_lognormal_median_spread_and_bounds():
    """ln(r / median) is a standard normal times sigma cut at +- c sigma: its mean 0, its
    variance sigma^2 (1 - 2 c phi(c) / (2 Phi(c) - 1)), the mean volume the property's."""
    sigma, c, r0 = 0.25, 2.0, 1e-3
    d = _deck(radius=r0, distribution="lognormal", sigma=sigma, truncation=c)
    n = 200_000
    r = grain_radii(d, n)
    z = np.log(r / r0) / sigma
    assert z.min() >= -c and z.max() <= c
    assert z.min() < -0.99 * c and z.max() > 0.99 * c
    nd = NormalDist()
    var = 1.0 - 2.0 * c * nd.pdf(c) / (2.0 * nd.cdf(c) - 1.0)
    se = math.sqrt(var / n)
    assert abs(z.mean()) < 5 * se
    assert abs(z.var() / var - 1.0) < 0.02
    assert abs(np.median(r) / r0 - 1.0) < 0.01
    v = 4.0 / 3.0 * math.pi * r ** 3
    assert abs(v.mean() / d.particles.mean_volume - 1.0) < 0.01
    assert d.particles.r_max == pytest.approx(r0 * math.exp(c * sigma))
    assert d.particles.r_min == pytest.approx(r0 * math.exp(-c * sigma))


def test_sieve_mass_fractions_and_class_bounds():
    """The sampled grains hold the table's mass fractions in each class, lie within its edges,
    and a class of fraction 0 holds none."""
    edges = [0.4e-3, 1e-3, 2e-3, 3e-3, 5e-3]
    frac = [0.2, 0.5, 0.0, 0.3]
    d = _deck(distribution="sieve", sieve={"diameters": edges, "mass_fractions": frac})
    n = 300_000
    r = grain_radii(d, n)
    dia = 2.0 * r
    assert dia.min() >= edges[0] and dia.max() <= edges[-1]
    m = dia ** 3
    k = np.searchsorted(edges, dia, side="right") - 1
    got = np.array([m[k == i].sum() for i in range(len(frac))]) / m.sum()
    assert got[2] == 0.0
    assert np.allclose(got, frac, atol=0.01)
    # within a class the diameters are uniform by number
    c1 = dia[k == 1]
    assert abs(c1.mean() - 1.5e-3) < 0.01 * 1.5e-3
    v = 4.0 / 3.0 * math.pi * r ** 3
    assert abs(v.mean() / d.particles.mean_volume - 1.0) < 0.01
    assert d.particles.radius is None
    assert d.particles.r_max == pytest.approx(2.5e-3) and d.particles.r_min == pytest.approx(0.2e-3)


@pytest.mark.parametrize("dist", ["lognormal", "sieve"])
def test_radii_depend_on_the_id_not_the_count(dist):
    kw = (dict(radius=1e-3, distribution="lognormal", sigma=0.2) if dist == "lognormal" else
          dict(distribution="sieve", sieve={"diameters": [1e-3, 2e-3, 4e-3], "mass_fractions": [0.5, 0.5]}))
    d = _deck(**kw)
    assert np.array_equal(grain_radii(d, 100), grain_radii(d, 1000)[:100])
    assert not np.array_equal(grain_radii(d, 100), grain_radii(_deck(**{**kw, "seed": 4}), 100))


def test_fill_height_counts_by_the_mean_volume():
    d = _deck(radius=1e-3, distribution="lognormal", sigma=0.3, fill_height=0.01, count=None)
    want = round(0.57 * 0.2 * 0.2 * 0.01 / d.particles.mean_volume)
    assert d.n_grains == want
    d = _deck(radius=1e-3, radius_spread=0.2, fill_height=0.01, count=None)
    assert d.n_grains == round(0.57 * 0.2 * 0.2 * 0.01 / (4.0 / 3.0 * math.pi * 1e-9))


@pytest.mark.parametrize("particles,words", [
    (dict(radius=1e-3, distribution="gamma"), ["particles.distribution", "'uniform'", "'lognormal'", "'sieve'"]),
    (dict(radius=1e-3, distribution="lognormal"), ["particles.sigma"]),
    (dict(radius=1e-3, distribution="lognormal", sigma=0.2, radius_spread=0.1), ["particles.radius_spread", "uniform"]),
    (dict(radius=1e-3, sigma=0.2), ["particles.sigma", "lognormal"]),
    (dict(radius=1e-3, distribution="lognormal", sigma=1.5), ["particles.sigma", "less than or equal to 1"]),
    (dict(distribution="sieve"), ["particles.sieve"]),
    (dict(distribution="lognormal", sigma=0.2), ["particles.radius", "required"]),
    (dict(radius=1e-3, distribution="sieve", sieve={"diameters": [1e-3, 2e-3], "mass_fractions": [1.0]}),
     ["particles.radius", "sieve"]),
    (dict(distribution="sieve", sieve={"diameters": [2e-3, 1e-3], "mass_fractions": [1.0]}),
     ["particles.sieve.diameters", "ascending"]),
    (dict(distribution="sieve", sieve={"diameters": [1e-3, 2e-3, 3e-3], "mass_fractions": [1.0]}),
     ["particles.sieve.mass_fractions", "2 bins"]),
    (dict(distribution="sieve", sieve={"diameters": [1e-3, 2e-3, 3e-3], "mass_fractions": [0.5, 0.6]}),
     ["particles.sieve.mass_fractions", "sum to 1"]),
    (dict(distribution="sieve", sieve={"diameters": [1e-3, 2e-3], "fractions": [1.0]}),
     ["particles.sieve", "allowed here: diameters, mass_fractions"]),
])
def test_bad_distributions_are_refused_naming_the_key(particles, words):
    with pytest.raises(DeckError) as e:
        _deck(**particles)
    msg = str(e.value)
    for w in words:
        assert w in msg, (w, msg)


def test_the_box_checks_take_the_largest_grain():
    """min(Lx, Ly) >= 4 r_max with r_max the distribution's largest radius."""
    with pytest.raises(DeckError, match="too small"):
        validate({"box": {"size": [0.015, 0.015, 0.2]}, "materials": MAT,
                  "particles": {"count": 10, "distribution": "sieve",
                                "sieve": {"diameters": [1e-3, 8e-3], "mass_fractions": [1.0]}}})


def test_a_bad_distribution_exits_2_from_the_cli(tmp_path):
    from typer.testing import CliRunner
    from cratersim.cli import app
    deck = tmp_path / "bed.toml"
    deck.write_text('[box]\nsize = [0.02, 0.02, 0.04]\n[particles]\nradius = 1e-3\ncount = 50\n'
                    'distribution = "bimodal"\n[materials.grain]\ndensity = 2500.0\n'
                    'youngs_modulus = 1e8\npoisson_ratio = 0.25\n')
    res = CliRunner().invoke(app, ["check", str(deck)])
    assert res.exit_code == 2
    assert "particles.distribution" in res.output and "'lognormal'" in res.output
    assert "Traceback" not in res.output
