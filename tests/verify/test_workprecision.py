"""The work-precision pieces that are cheap enough for the default run."""
import numpy as np

from cratersim.verify.workprecision import binary_errors


def test_binary_errors_fall_with_dt():
    fine, coarse = binary_errors(0.05), binary_errors(0.4)
    for k in ("contact_time_error", "peak_force_error"):
        assert np.isfinite(fine[k]) and np.isfinite(coarse[k])
        assert fine[k] < coarse[k]
        assert fine[k] < 2e-3  # Hertz theory within 0.2 % at 0.05 of the limit
    assert fine["restitution_error"] < 0.01
    assert coarse["steps_per_contact"] < fine["steps_per_contact"]


def test_oblique_collision_error_falls_with_dt():
    """The stick-slip collision of the work-precision report: within 2 % of its reference at the
    default safety, and closer at a finer one (the slider converges in dt)."""
    fine, default = binary_errors(0.05), binary_errors(0.2)
    assert default["oblique_tangential_error"] < 0.02
    assert fine["oblique_tangential_error"] < default["oblique_tangential_error"]
