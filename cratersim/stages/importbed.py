"""Import stage: grains from another code's file (cratersim.io.foreign) written as a bed file that
`cratersim impact` takes like one from `cratersim deposit`.

The deck (--deck, default the built-in small bed deck) gives materials, contact law, walls,
gravity and guard; the bed's deck is that deck with the file's box (or the deck's) and a
[particles] table describing the imported grains (count, the radius range as radius and
radius_spread, the material).  Coordinates: the file's box lower corner moves to the origin
(cratersim's box is [0, Lx] x [0, Ly] x [0, Lz], floor at z = 0); shift_floor then puts the
lowest grain bottom at z = 0.  Refused (exit 2, nothing written): centres outside the box, and
grain-grain or grain-wall overlaps deeper than guard.max_overlap of the smaller radius.
relax: the deposit stage's settle phases run on the imported grains (deposit._continue): the
settling criterion, and with deposit.method = "fall" and deposit.youngs_modulus its modulus ramp.
"""
from __future__ import annotations

import math
import time as _time
from pathlib import Path

import numpy as np

from ..errors import DeckError, FileFormatError
from ..io import foreign
from ..io.files import Output, check_new_output

BUILTIN_DECK = Path(__file__).resolve().parents[1] / "decks" / "bed_small.toml"


def parse_types(spec: str | None, types: np.ndarray, default: str) -> dict[int, str]:
    """--types "1=quartz,2=quartz" (or "*=glass"): a material name for every type in the file."""
    table: dict = {}
    for item in (spec or "").split(","):
        if not item.strip():
            continue
        k, sep, v = item.partition("=")
        k, v = k.strip(), v.strip()
        if not sep or not v or not (k == "*" or k.lstrip("-").isdigit()):
            raise DeckError(f"--types {spec!r}: expected TYPE=MATERIAL pairs, e.g. --types 1=quartz,2=quartz "
                            f"or --types '*=quartz'")
        table["*" if k == "*" else int(k)] = v
    if not table:
        table["*"] = default
    out = {}
    for t in np.unique(types).tolist():
        m = table.get(t, table.get("*"))
        if m is None:
            raise DeckError(f"--types {spec!r}: no material for type {t} (the file's types: "
                            f"{', '.join(str(x) for x in np.unique(types))}); add {t}=MATERIAL or *=MATERIAL")
        out[t] = m
    return out


def deck_data(deck_path, sets) -> tuple[dict, Path]:
    """The import's deck (--deck, or the built-in bed deck) with its --set overrides, as a dict."""
    from ..deck import apply_overrides, read_toml
    path = Path(deck_path) if deck_path is not None else BUILTIN_DECK
    return apply_overrides(read_toml(path), list(sets or [])), path


def bed_deck(data, path, L, radius, material):
    """The deck written into the bed: data with box.size L (None: its own) and [particles] for the grains."""
    from ..deck import to_toml, validate
    data = dict(data)
    mats = data.get("materials") or {}
    if material not in mats:
        raise DeckError(f"--types: material {material!r} is not a [materials] table of {path} "
                        f"(defined: {', '.join(sorted(mats)) or 'none'})")
    for k in ("impact", "projectile"):
        data.pop(k, None)
    if L is not None:
        data["box"] = dict(data.get("box") or {}, size=[float(x) for x in L])
    rmin, rmax = float(radius.min()), float(radius.max())
    seed = (data.get("particles") or {}).get("seed", 1)
    data["particles"] = dict(radius=0.5 * (rmin + rmax), radius_spread=(rmax - rmin) / (rmax + rmin),
                             count=int(radius.shape[0]), material=material, seed=seed)
    deck = validate(data, str(path))
    return deck, to_toml(deck.model_dump(mode="json", exclude_none=True))


def deepest_overlap(pos, rad, block=4_000_000):
    """(overlap / smaller radius, i, j) of the deepest grain-grain overlap, (0, -1, -1) if none:
    cells of one largest diameter, each grain against the 27 cells around its own."""
    n = rad.shape[0]
    best = (0.0, -1, -1)
    if n < 2:
        return best
    c = 2.0 * float(rad.max())
    ijk = ((pos - pos.min(axis=0)) // c).astype(np.int64)
    dims = ijk.max(axis=0) + 1
    key = lambda a: a[:, 0] + dims[0] * (a[:, 1] + dims[1] * a[:, 2])
    order = np.argsort(key(ijk), kind="stable")
    skey = key(ijk)[order]
    offsets = np.array([(a, b, e) for a in (-1, 0, 1) for b in (-1, 0, 1) for e in (-1, 0, 1)])
    start = np.empty((n, 27), np.int64)
    cnt = np.empty((n, 27), np.int64)
    for k, o in enumerate(offsets):
        nb = ijk + o
        ok = np.all((nb >= 0) & (nb < dims), axis=1)
        kk = key(nb)
        start[:, k] = np.searchsorted(skey, kk, "left")
        cnt[:, k] = np.where(ok, np.searchsorted(skey, kk, "right") - start[:, k], 0)
    per = cnt.sum(axis=1)
    i0 = 0
    while i0 < n:  # blocks of grains with at most `block` candidate pairs
        i1 = max(i0 + 1, int(np.searchsorted(np.cumsum(per[i0:]), block)) + i0)
        c_ = cnt[i0:i1].ravel()
        s_ = start[i0:i1].ravel()
        i = np.repeat(np.repeat(np.arange(i0, i1), 27), c_)
        off = np.arange(int(c_.sum())) - np.repeat(np.cumsum(c_) - c_, c_)
        j = order[np.repeat(s_, c_) + off]
        keep = i < j
        i, j = i[keep], j[keep]
        if i.size:
            d = np.sqrt(np.einsum("ij,ij->i", pos[i] - pos[j], pos[i] - pos[j]))
            ov = (rad[i] + rad[j] - d) / np.minimum(rad[i], rad[j])
            k = int(np.argmax(ov))
            if ov[k] > best[0]:
                best = (float(ov[k]), int(i[k]), int(j[k]))
        i0 = i1
    return best


def check_placement(g, pos, deck, frame: str):
    """Refuse centres outside the box and overlaps deeper than guard.max_overlap."""
    L = np.array(deck.box.size)
    lim = deck.guard.max_overlap
    out = np.flatnonzero(np.any((pos < 0.0) | (pos > L), axis=1))
    if out.size:
        i = int(out[0])
        x, y, z = pos[i]
        raise FileFormatError(
            f"{g.at(i)}: grain id {g.ids[i]} at ({x:.6g}, {y:.6g}, {z:.6g}) m lies outside the box "
            f"[0, {L[0]:g}] x [0, {L[1]:g}] x [0, {L[2]:g}] m ({frame}; {out.size} grain"
            f"{'s' if out.size > 1 else ''} outside): give a box that holds the grains (--box, the deck's "
            f"box.size), --shift-floor, or check --scale")
    r = g.radius
    if deck.walls.enabled:
        walls = [("the floor", pos[:, 2]), ("the wall x = 0", pos[:, 0]), (f"the wall x = {L[0]:g}", L[0] - pos[:, 0]),
                 ("the wall y = 0", pos[:, 1]), (f"the wall y = {L[1]:g}", L[1] - pos[:, 1])]
        if deck.box.lid:
            walls.append((f"the lid z = {L[2]:g}", L[2] - pos[:, 2]))
        # (no walls on the periodic sides, box.periodic)
        walls = [w for w in walls if not any(f"{a} =" in w[0] for a in deck.box.periodic)]
        for name, gap in walls:
            ov = (r - gap) / r
            i = int(np.argmax(ov))
            if ov[i] > lim:
                raise FileFormatError(
                    f"{g.at(i)}: grain id {g.ids[i]} overlaps {name} by {ov[i]:.3g} of its radius, above "
                    f"guard.max_overlap = {lim:g} ({frame}): the impact's guard would stop at its first step")
    ov, i, j = deepest_overlap(pos, r)
    if ov > lim:
        a, b = sorted((i, j), key=lambda k: g.line[k])
        raise FileFormatError(
            f"{g.at(b)}: grain id {g.ids[b]} overlaps grain id {g.ids[a]} (line {g.line[a]}) by {ov:.3g} of the "
            f"smaller radius, above guard.max_overlap = {lim:g}: the impact's guard would stop at its first step "
            f"(a diameter column read as a radius? a wrong --scale?)")


def run_import(src, out_path, console, fmt=None, deck_path=None, sets=(), columns=None, skip=0, scale=1.0,
               types=None, box_from=None, shift_floor=False, relax=False, force=False):
    from .check import refuse_static_load, refuse_stiff_dashpots
    from ..physics.tables import build_tables, material_names
    from ..physics.timestep import time_step
    from ..scene import make_simulation
    from .deposit import _continue, _settled
    w0 = _time.time()
    out_path = Path(out_path)
    check_new_output(out_path, force)
    if box_from not in (None, "file", "deck"):
        raise DeckError(f"--box {box_from!r}: allowed are file and deck")
    g = foreign.read(src, fmt, columns=columns, skip=skip, scale=scale)
    pos = g.pos.copy()
    if box_from == "file" and g.box is None:
        raise DeckError(f"--box file: {src} ({g.fmt}) gives no box; use the deck's (--box deck)")
    if g.box is not None:
        pos -= g.box[:, 0]
    frame = "the file's box corner moved to the origin" if g.box is not None else "the file's coordinates"
    if shift_floor:
        dz = float(np.min(pos[:, 2] - g.radius))
        pos[:, 2] -= dz
        frame += f", shifted by {-dz:.6g} m in z (--shift-floor)"
    # the material of the types: one grain material per bed
    data, dpath = deck_data(deck_path, sets)
    mats = parse_types(types, g.types, (data.get("particles") or {}).get("material", "grain"))
    used = sorted(set(mats.values()))
    if len(used) > 1:
        raise DeckError(f"--types maps the file's types to {', '.join(used)}: a cratersim bed holds one grain "
                        f"material (particles.material); map every type to one of them")
    use_file_box = g.box is not None and box_from != "deck"
    L = (g.box[:, 1] - g.box[:, 0]) if use_file_box else None
    deck, text = bed_deck(data, dpath, L, g.radius, used[0])
    check_placement(g, pos, deck, frame)
    mat_name = deck.particles.material
    rho = deck.materials[mat_name].density
    if g.density is not None and not np.allclose(g.density, rho, rtol=1e-6, atol=0.0):
        console.warn(f"{src}: densities {g.density.min():g} .. {g.density.max():g} kg/m^3 in the file; the bed "
                     f"takes materials.{mat_name}.density = {rho:g} kg/m^3 from {dpath}")
    n = g.ids.shape[0]
    names = material_names(deck)
    E_real = deck.materials[mat_name].youngs_modulus
    E_fall = deck.deposit.youngs_modulus if relax and deck.deposit.method == "fall" else None
    over = {mat_name: E_fall} if E_fall else {}
    tables = build_tables(deck, names, over)
    speed = float(np.max(np.linalg.norm(g.vel, axis=1))) if g.vel is not None and n else 0.0
    v_max = max(math.sqrt(2.0 * deck.gravity.g * float(g.radius.max())), speed, 0.1)
    lim = time_step(deck, tables, 0, float(g.radius.min()), v_max)
    if relax:
        if not deck.walls.enabled:
            raise DeckError("--relax with walls.enabled = false: the grains would settle on no floor; keep the walls")
        refuse_stiff_dashpots(deck, [mat_name])
        refuse_static_load(deck, [(tables, n, float(g.radius.mean()), lim.dt, "the relaxation")])
    sim = make_simulation(deck, pos, g.radius, vel=g.vel, omg=g.omg, tables=tables)
    sim.E_override = over
    sim.set_dt(lim.dt)
    out = Output(out_path, "bed", text, n, g.radius, np.zeros(n, np.int64), names, force=force)
    out.f["grains/source_id"] = g.ids
    out.f["grains/source_type"] = g.types
    settled = bool(_settled(sim, deck))
    progress = dict(phase="fall" if relax else "done", ramp_k=0, stages=[], check_dt=deck.deposit.check_interval,
                    next_check=deck.deposit.check_interval, settled=settled, settle_time=0.0, wall_start=w0,
                    placement_wall=0.0, placement_unrested=0, method="import",
                    bed_attrs=dict(source_file=str(Path(src).resolve()), source_format=g.fmt, relaxed=bool(relax),
                                   youngs_modulus_fall=float(E_fall or E_real)))
    L = deck.box.size
    console.print(f"import: {n} grains from {src} ({g.fmt}), box {L[0]:g} x {L[1]:g} x {L[2]:g} m "
                  f"({'file' if use_file_box else 'deck'}), material {mat_name} ({dpath}), "
                  + (f"relaxed at dt = {sim.dt:.3g} s" if relax else "as they are"))
    return _continue(sim, out, progress, deck, text, out_path, console, None)
