"""cratersim: DEM simulation of impacts into granular beds (Wada, Senshu & Matsui)."""
__version__ = "0.1.0"
