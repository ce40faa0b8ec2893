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
