"""What a run's summary reports: whether it is partial, and the quantities the comparison
table and the reproduction page give per run."""
from __future__ import annotations


def is_partial(run) -> bool:
    """A run stopped before its end (its summary's status.partial)."""
    return bool((run.get("status") or {}).get("partial"))


#: the quantities of the comparison table: key, name, unit scale, unit
QUANTITIES = (
    ("transient_radius", "transient crater radius", 1e2, "cm"),
    ("t_transient", "time of the transient crater (after contact)", 1e3, "ms"),
    ("t_max_depth", "time of maximum depth (after contact)", 1e3, "ms"),
    ("max_depth", "maximum depth", 1e2, "cm"),
    ("pi_R", "pi_R at the run's pi_2", 1.0, ""),
    ("ejecta_slope", "ejecta slope d ln V(>v) / d ln v", 1.0, ""),
    ("Z", "fitted Z", 1.0, ""),
    ("centre_depth", "Z-model flow centre depth", 1e3, "mm"),
    ("porosity", "porosity", 1e2, "%"),
)


def run_quantities(run) -> dict:
    """The values of QUANTITIES for one run (None where not measured)."""
    ej = run.get("ejecta") or {}
    zm = run.get("zmodel") or {}
    tr = (run.get("crater") or {}).get("transient") or {}
    t_tr = tr.get("time_since_contact", tr.get("time"))
    e = ej.get("e")
    return {
        "transient_radius": run.get("transient_radius"),
        "t_transient": t_tr,
        "t_max_depth": run.get("t_max_depth"),
        "max_depth": run.get("max_depth"),
        "pi_R": run.get("pi_R"),
        "ejecta_slope": -e if e is not None else None,
        "Z": zm.get("Z"),
        "centre_depth": zm.get("depth"),
        "porosity": run.get("porosity"),
    }
