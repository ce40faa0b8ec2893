"""The one definition of the cratersim HDF5 layout (format version 1).

Every file (bed, impact output, checkpoint) carries root attributes
    format = "cratersim", format_version = 1, kind = "bed" | "impact" | "checkpoint",
    code_version, created (ISO 8601 UTC), deck (the resolved deck as TOML text).

Output files (bed and impact):
    /grains       id (N,) int64 = 0..N-1, radius (N,), material (N,) int  [attr material_names]
                  every per-grain dataset below is in id order
    /snapshots    time (S,), step (S,), pos (S,N,3), vel (S,N,3)   (float64, chunked per snapshot)
    /energy       time (E,) and one (E,) column per ENERGY_COLUMNS name  [J]
    /state        the final full state (see checkpoint) so a bed can seed an impact
    /bed          attrs: surface_height, porosity, bulk_density, contacts_per_grain,
                  region (x0,x1,y0,y1,z0,z1), settled, settle_time, youngs_modulus_fall
    /deposit      stages table: youngs_modulus, dt, time, surface_height, contacts_per_grain, max_speed
    imported beds (`cratersim import`): /bed method = "import", source_file, source_format, relaxed;
                  /grains source_id, source_type (N,) int64: each grain's id and type in that file
Impact output only:
    /impact       attrs: velocity U, angle (deg), radius a, mass m_p, density, material, g,
                  surface_height (pre-impact surface z), impact_point (x, y), bulk_density rho_t,
                  grain_radius, t_contact (first projectile contact, s; nan if none), bed_file
    /projectile   time (P,), pos (P,3), vel (P,3), force (P,3), dt (P,) the time step and step (P,)
                  the step count at each row (time.adaptive: dt(t))
    /ejecta       launch_time (N,) nan = never ejected, launch_pos (N,3), launch_vel (N,3),
                  initial_pos (N,3)  [attr surface_level: the crossing height used]
    /escaped      id (M,), time (M,), pos (M,3), vel (M,3)  grains that left the domain
    /xdmf         <k>/pos, <k>/vel (N,3): HDF5 virtual datasets, snapshot k of /snapshots/pos and
                  vel (no copy; one k per distinct snapshot time), written with the ParaView
                  sidecar OUTPUT.xdmf (cratersim.io.xdmf) when the impact completes
Checkpoints (`<output>.ckpt`): /state (arrays in their current order, list and history
included: restart is bitwise exact), /progress attrs (stage bookkeeping), plus the output's
root attributes.  All lengths m, times s, speeds m/s, masses kg, densities kg/m^3, energies J.
"""
FORMAT = "cratersim"
FORMAT_VERSION = 1

ENERGY_COLUMNS = ("kinetic", "rotational", "potential", "elastic_normal", "elastic_tangential",
                  "dissipated_normal", "dissipated_tangential", "dissipated_wall", "work_modulus",
                  "total", "contacts")
