"""Analysis of cratersim HDF5 output: surface, crater, ejecta, Z-model, pi-scaling, report.

numpy + h5py only (matplotlib for PNG figures, imported lazily; rich for tables, imported
inside :func:`print_summary`), so importing this package never compiles a kernel.
"""
from .crater import crater_timeseries, measure_crater, transient_crater
from .ejecta import cumulative_volume, fit_ejecta_distribution, launch_angles, volume_faster_than
from .report import analyse_files, analyse_run, print_summary
from .scaling import EXPERIMENTAL_LAWS, PAPER_LAW, fit_pi_scaling, pi_2, pi_R
from .surface import radial_profile, surface_height_map, surface_points
from .zmodel import fit_zmodel, predict_launch_distance

__all__ = [
    "analyse_files", "analyse_run", "print_summary",
    "crater_timeseries", "measure_crater", "transient_crater",
    "cumulative_volume", "volume_faster_than", "fit_ejecta_distribution", "launch_angles",
    "fit_pi_scaling", "pi_2", "pi_R", "PAPER_LAW", "EXPERIMENTAL_LAWS",
    "surface_height_map", "surface_points", "radial_profile",
    "fit_zmodel", "predict_launch_distance",
]
