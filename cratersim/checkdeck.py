"""`cratersim check`: the resolved deck and the numbers it implies."""
from __future__ import annotations

#: particle-steps/s of the 25k settled bed on 2 threads of the 2-core development machine (the
#: lower end of bench/bed_throughput.py's and bench/peers.py's range, docs/performance.md): the
#: basis of the run-time prediction
RATE_2_THREADS = 1.3e7
RATE_2_THREADS_FRICTIONLESS = 3.0e7


def bytes_per_grain(tangent: bool, nb: int = 0) -> float:
    """State bytes per grain, less the fixed batch buffers (State.fixed_bytes)."""
    from .state import State
    n = 2000
    st = State(n, nb, tangent, 1)
    return (st.bytes() - st.fixed_bytes()) / n


def derived(deck) -> list[tuple[str, str]]:
    from .stages.deposit import plan
    rows = []
    n = deck.n_grains
    if deck.impact is None:
        pl = plan(deck)
        lf, lr = pl["limits_fall"], pl["limits_real"]
        rows += [("stage", "deposit"), ("grains", f"{n}"),
                 ("largest expected closing speed", f"{lf.v_max:.3g} m/s (free fall from {pl['fall_top']:.3g} m)"),
                 ("Rayleigh time (fall modulus)", f"{lf.rayleigh:.4g} s"),
                 ("Hertz contact time at that speed", f"{lf.hertz:.4g} s"),
                 ("dt for the fall", f"{lf.dt:.4g} s, set by {lf.limit} x safety {lf.safety:g}"),
                 ("dt at the real modulus", f"{lr.dt:.4g} s, set by {lr.limit}")]
        tangent = deck.contact.friction > 0 or deck.walls.friction > 0
        steps = deck.time.end / lf.dt
    else:
        from .stages.impact import plan_impact, refuse_impact
        ip = plan_impact(deck)
        refuse_impact(deck, ip)
        lim = ip["limits"]
        rows += [("stage", "impact"), ("bed", deck.impact.bed), ("grains", f"{ip['n']}"),
                 ("projectile", f"a = {deck.projectile.radius:g} m, m = {ip['m_p']:.4g} kg, U = "
                                f"{deck.projectile.velocity:g} m/s, angle {deck.projectile.angle:g} deg"),
                 ("pi_2 = 3.22 g a / U^2", f"{ip['pi2']:.4g}"),
                 ("Rayleigh time", f"{lim.rayleigh:.4g} s"),
                 ("Hertz contact time at U (grain-projectile)", f"{lim.hertz:.4g} s"),
                 ("dt", f"{lim.dt:.4g} s, set by {lim.limit} x safety {lim.safety:g}"),
                 ("expected peak projectile overlap", f"{ip['overlap_ratio']:.3g} of a grain radius "
                                                      f"(limit impact.max_overlap = {deck.impact.max_overlap:g})")]
        tangent = deck.contact.friction > 0 or deck.walls.friction > 0
        steps = deck.time.end / lim.dt
    bpg = bytes_per_grain(tangent)
    from .state import batch_bytes
    fixed = batch_bytes(n)
    rate = RATE_2_THREADS if tangent else RATE_2_THREADS_FRICTIONLESS
    rows += [("steps to time.end", f"{steps:.4g}"),
             ("particle-steps", f"{steps * n:.3g}"),
             ("predicted wall time", f"{steps * n / rate / 3600:.3g} h at {rate:.2g} particle-steps/s "
                                     f"(2 threads, settled bed, bench/bed_throughput.py on the 2-core "
                                     f"development machine; scale by your own rate)"),
             ("memory estimate", f"{(bpg * n + fixed) / 1e6:.1f} MB ({bpg:.0f} bytes per grain, "
                                 f"{fixed / 1e6:.1f} MB fixed)"),
             ("friction and rotation", (f"on, Coulomb limit mu times the "
                                        f"{'total' if deck.contact.friction_cap == 'normal' else 'elastic'} "
                                        f"normal force (contact.friction_cap)")
              if tangent else "off (mu = 0: no history, no rotation)"),
             ("gravity", f"{deck.gravity.g:g} m/s^2" if deck.gravity.g > 0 else "off")]
    return rows


def report(deck, text: str, con):
    con.print("# resolved deck")
    con.print(text, markup=False)
    con.table("derived", derived(deck))
