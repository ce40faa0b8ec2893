"""pi-scaling: the pi groups, the law tables and the fit with its uncertainties."""
import math

import numpy as np
import pytest

from cratersim.analysis import scaling


def test_pi_groups():
    m_p = 4.0 / 3.0 * math.pi * 0.003 ** 3 * 2700.0
    assert scaling.pi_2(9.8, 0.003, 300.0) == pytest.approx(3.22 * 9.8 * 0.003 / 300.0 ** 2)
    assert scaling.pi_R(0.0495, 1500.0, m_p) == pytest.approx(0.0495 * (1500.0 / m_p) ** (1.0 / 3.0))


def test_paper_run_lies_on_the_paper_law():
    # U = 300 m/s, a = 3 mm aluminium, R = 4.95 cm, quartz bed at porosity 0.43
    m_p = 4.0 / 3.0 * math.pi * 0.003 ** 3 * 2700.0
    p2 = scaling.pi_2(9.8, 0.003, 300.0)
    pR = scaling.pi_R(0.0495, 2650.0 * (1 - 0.43), m_p)
    assert pR == pytest.approx(scaling.law(p2, 0.89, 0.165), rel=0.05)


def test_law_tables():
    assert (scaling.PAPER_LAW["K"], scaling.PAPER_LAW["beta"]) == (0.89, 0.165)
    got = {l["name"]: (l["K"], l["beta"]) for l in scaling.EXPERIMENTAL_LAWS}
    assert got == {"quartz sand": (0.71, 0.175), "dry sand": (0.84, 0.17), "wet sand": (0.8, 0.22)}


def test_noise_free_fit_is_exact():
    pi2 = np.geomspace(1e-7, 1e-4, 9)
    fit = scaling.fit_pi_scaling(pi2, 0.89 * pi2 ** -0.165)
    assert fit.K == pytest.approx(0.89, rel=1e-12)
    assert fit.beta == pytest.approx(0.165, rel=1e-12)
    assert fit.beta_err < 1e-12 and fit.K_err < 1e-12
    assert fit.n == 9


def test_noisy_fit_within_its_uncertainty_and_the_uncertainty_is_right():
    pi2 = np.geomspace(1e-7, 1e-4, 12)
    sigma = 0.05
    xm = np.log(pi2).mean()
    sxx = np.sum((np.log(pi2) - xm) ** 2)
    beta_sd = sigma / np.sqrt(sxx)                      # the true standard deviation of beta-hat
    lnK_sd = sigma * np.sqrt(1 / pi2.size + xm ** 2 / sxx)
    betas, errs, lnKs, lnK_errs = [], [], [], []
    for seed in range(400):
        noise = np.random.default_rng(seed).normal(0.0, sigma, pi2.size)
        fit = scaling.fit_pi_scaling(pi2, 0.71 * pi2 ** -0.175 * np.exp(noise))
        betas.append(fit.beta); errs.append(fit.beta_err)
        lnKs.append(np.log(fit.K)); lnK_errs.append(fit.lnK_err)
        if seed == 0:
            assert abs(fit.beta - 0.175) < 3 * fit.beta_err
            assert abs(np.log(fit.K) - np.log(0.71)) < 3 * fit.lnK_err
            assert fit.K_err == pytest.approx(fit.K * fit.lnK_err)
    assert np.mean(betas) == pytest.approx(0.175, abs=3 * beta_sd / np.sqrt(400))
    assert np.std(betas) == pytest.approx(beta_sd, rel=0.1)
    assert np.mean(errs) == pytest.approx(beta_sd, rel=0.1)
    assert np.std(lnKs) == pytest.approx(lnK_sd, rel=0.1)
    assert np.mean(lnK_errs) == pytest.approx(lnK_sd, rel=0.1)


def test_two_runs_exact_line_without_uncertainty_and_one_run_refused():
    fit = scaling.fit_pi_scaling([1e-6, 1e-5], [8.0, 6.0])
    assert np.isnan(fit.beta_err) and np.isnan(fit.K_err)
    fit = scaling.fit_pi_scaling([1e-6, 1e-5], 0.84 * np.array([1e-6, 1e-5]) ** -0.17)
    assert fit.beta == pytest.approx(0.17) and fit.K == pytest.approx(0.84)
    with pytest.raises(ValueError):
        scaling.fit_pi_scaling([1e-6], [8.0])
    with pytest.raises(ValueError):
        scaling.fit_pi_scaling([1e-6, 1e-6], [8.0, 9.0])


def test_comparison_rows():
    pi2 = np.array([1e-6, 1e-5])
    rows = scaling.compare_laws(pi2, scaling.law(pi2, 0.89, 0.165), None)
    names = [r["name"] for r in rows]
    assert names == ["Wada et al. DEM", "quartz sand", "dry sand", "wet sand"]
    assert rows[0]["rms_log_dev"] == pytest.approx(0.0, abs=1e-12)
    assert rows[0]["mean_ratio"] == pytest.approx(1.0)
    dry = rows[2]
    expect = np.sqrt(np.mean(np.log(scaling.law(pi2, 0.89, 0.165) / scaling.law(pi2, 0.84, 0.17)) ** 2))
    assert dry["rms_log_dev"] == pytest.approx(expect)
