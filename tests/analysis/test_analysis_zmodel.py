"""Z-model streamlines, launch-distance prediction and the (Z, depth) fit against exact flows."""
import numpy as np
import pytest

from cratersim.analysis import synthetic, zmodel


def test_golden_section_finds_a_parabola_minimum():
    x, fx, n = zmodel.golden_section(lambda x: (x - 1.234) ** 2 + 5.0, -3.0, 7.0, tol=1e-9)
    assert x == pytest.approx(1.234, abs=1e-6)     # f is flat to rounding within ~1e-8
    assert fx == pytest.approx(5.0)


@pytest.mark.parametrize("Z", [2.5, 3.0, 4.0])
def test_centre_at_surface_matches_the_paper_formula(Z):
    # grains at (r, theta) from a centre on the surface: x = r / (1 - cos theta)^(1/(Z-2))
    r = np.array([0.3, 0.5, 0.2, 0.7])
    th = np.radians([30.0, 60.0, 85.0, 89.0])
    pos = np.column_stack([r * np.sin(th) * np.cos(1.0), r * np.sin(th) * np.sin(1.0), -r * np.cos(th)])
    expected = r / (1.0 - np.cos(th)) ** (1.0 / (Z - 2.0))
    got = zmodel.predict_launch_distance(pos + [1.0, 2.0, 5.0], (1.0, 2.0), 5.0, Z, 0.0)
    assert np.allclose(got, expected, rtol=1e-12)
    # a grain in the surface plane is launched where it sits
    assert zmodel.predict_launch_distance([[1.4, 2.0, 5.0]], (1.0, 2.0), 5.0, Z)[0] == pytest.approx(0.4)


def test_buried_centre_launch_point_is_on_the_same_streamline():
    Z, d = 4.0, 0.1
    k = 1.0 / (Z - 2.0)
    pos = np.array([[0.3, 0.0, -0.2], [0.0, 0.5, -0.05], [0.2, 0.2, -0.3]])
    x = zmodel.predict_launch_distance(pos, (0.0, 0.0), 0.0, Z, d)
    r0_grain = zmodel.streamline_constant(pos, (0.0, 0.0), 0.0, Z, d)
    # the surface point (x, 0) from the centre at (0, -d): r_s = hypot(x, d), cos = -d / r_s
    rs = np.hypot(x, d)
    r0_surface = rs / (1.0 + d / rs) ** k
    assert np.allclose(r0_surface, r0_grain, rtol=1e-10)
    # the plotted streamline ends at x and passes through the grain
    rho, z = zmodel.streamline(Z, d, x[0], n=20001)
    assert rho[-1] == pytest.approx(x[0]) and z[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.min(np.hypot(rho - 0.3, z + 0.2)) < 1e-4


def test_streamline_that_meets_the_axis_below_the_surface_has_no_prediction():
    # a grain just above a deep centre, close to the axis
    x = zmodel.predict_launch_distance([[0.001, 0.0, -0.05]], (0.0, 0.0), 0.0, 3.0, 0.2)
    assert np.isnan(x[0])


def test_fit_recovers_Z3_with_the_centre_at_the_surface():
    ip, lp = synthetic.zmodel_sample(2000, 3.0, 0.0, 0.05, rng=np.random.default_rng(1))
    fit = zmodel.fit_zmodel(ip, lp, (0.0, 0.0), 0.0)
    assert abs(fit.Z - 3.0) < 0.01
    assert fit.depth < 1e-3 * 0.05
    assert fit.residual < 1e-4
    assert fit.n == 2000
    assert fit.residual_paper < 1e-12          # the paper's Z = 3 at the surface is exact here


def test_fit_recovers_Z4_and_a_buried_centre():
    R, d = 0.05, 0.006
    ip, lp = synthetic.zmodel_sample(2000, 4.0, d, R, rng=np.random.default_rng(2),
                                     surface_level=0.03, impact_point=(0.1, 0.1))
    fit = zmodel.fit_zmodel(ip, lp, (0.1, 0.1), 0.03)
    assert abs(fit.Z - 4.0) < 0.1
    assert abs(fit.depth - d) < 0.02 * R
    assert fit.fraction_predicted == 1.0
    assert fit.residual_paper > 0.1            # Z = 3 at the surface does not fit this flow


def test_fit_tolerates_scatter():
    rng = np.random.default_rng(5)
    ip, lp = synthetic.zmodel_sample(3000, 3.0, 0.0, 0.05, rng=rng)
    lp[:, :2] *= np.exp(0.05 * rng.standard_normal(len(lp)))[:, None]     # 5 % scatter in x
    fit = zmodel.fit_zmodel(ip, lp, (0.0, 0.0), 0.0)
    assert abs(fit.Z - 3.0) < 0.1
    assert fit.depth < 0.05 * 0.05
    assert fit.residual == pytest.approx(0.05, rel=0.3)


def test_too_few_grains_give_nan():
    fit = zmodel.fit_zmodel(np.zeros((0, 3)), np.zeros((0, 3)), (0.0, 0.0), 0.0)
    assert fit.n == 0 and np.isnan(fit.Z)
