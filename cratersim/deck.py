"""Input decks: TOML -> validated, frozen pydantic models (SI units throughout).

Validation happens once, here; below the stages nothing sees TOML or a dict.  Every error
names the file, the key path and what is allowed (see man/cratersim-deck.5).
"""
from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path
from typing import Any, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .errors import DeckError

RCP = 0.64  # random close packing fraction: a box must hold the grains below it


class _M(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class Material(_M):
    density: float = Field(gt=0, description="grain density rho (kg/m^3)")
    youngs_modulus: float = Field(gt=0, description="Young's modulus E (Pa)")
    poisson_ratio: float = Field(ge=-0.99, lt=0.5, description="Poisson ratio nu (-)")


class Box(_M):
    size: tuple[float, float, float] = Field(description="box edge lengths Lx, Ly, Lz (m); floor at z=0")
    lid: bool = Field(False, description="a wall at z = Lz as well")
    periodic: list[str] = Field(default_factory=list, description="periodic sides: \"x\", \"y\" or both; a grain leaving one "
                                                     "side enters the other, contacts act across the seam, and "
                                                     "those sides have no walls")

    @field_validator("size")
    @classmethod
    def _pos(cls, v):
        if any(x <= 0 for x in v):
            raise ValueError("every box edge must be > 0 m")
        return v

    @field_validator("periodic", mode="before")
    @classmethod
    def _axes(cls, v):
        if isinstance(v, str):
            v = [v]
        if not isinstance(v, (list, tuple)) or not all(isinstance(a, str) for a in v):
            raise ValueError(f"box.periodic = {v!r}: give a list of axes, \"x\", \"y\" or both (e.g. [\"x\", \"y\"])")
        bad = [a for a in v if a not in ("x", "y")]
        if bad:
            raise ValueError(f"box.periodic = {list(v)}: {bad[0]!r} is not a periodic axis; allowed \"x\" and \"y\" "
                             f"(the floor is always a wall, the top open or the lid)")
        if len(set(v)) != len(v):
            raise ValueError(f"box.periodic = {list(v)}: an axis is given twice; give each of \"x\", \"y\" once")
        return sorted(v)


class Sieve(_M):
    diameters: list[float] = Field(description="diameter bin edges, ascending (m): K + 1 values for K bins")
    mass_fractions: list[float] = Field(description="mass fraction of each bin (-): K values >= 0 summing to 1")

    @model_validator(mode="after")
    def _table(self):
        d, f = self.diameters, self.mass_fractions
        if len(d) < 2:
            raise ValueError("particles.sieve.diameters: give at least two bin edges (m)")
        if not all(x > 0 and math.isfinite(x) for x in d) or any(b <= a for a, b in zip(d, d[1:])):
            raise ValueError(f"particles.sieve.diameters = {d}: the bin edges must be > 0 m and strictly ascending")
        if len(f) != len(d) - 1:
            raise ValueError(f"particles.sieve.mass_fractions: {len(f)} values for {len(d) - 1} bins "
                             f"(one fraction per pair of neighbouring diameters)")
        if any(not (x >= 0 and math.isfinite(x)) for x in f) or not abs(sum(f) - 1.0) <= 1e-3:
            raise ValueError(f"particles.sieve.mass_fractions = {f}: each must be >= 0 and they must sum to 1 "
                             f"(within 0.001; now {sum(f):.6g})")
        return self

    def bins(self):
        """(lower edges, upper edges, number fraction) of the bins with grains: within a bin the
        diameters are uniform by number, so the bin's mean d^3 is (hi^4 - lo^4) / (4 (hi - lo))."""
        lo, hi = self.diameters[:-1], self.diameters[1:]
        f = [x / sum(self.mass_fractions) for x in self.mass_fractions]
        d3 = [(b ** 4 - a ** 4) / (4.0 * (b - a)) for a, b in zip(lo, hi)]
        w = [x / c for x, c in zip(f, d3)]
        k = [i for i, x in enumerate(f) if x > 0]
        tot = sum(w)
        return [lo[i] for i in k], [hi[i] for i in k], [w[i] / tot for i in k]


DISTRIBUTIONS = ("uniform", "lognormal", "sieve")


class Particles(_M):
    radius: Optional[float] = Field(None, gt=0, description="grain radius (m): the mean of a uniform spread, the "
                                                            "median of a lognormal; not given with a sieve")
    distribution: Literal["uniform", "lognormal", "sieve"] = Field(
        "uniform", description="grain sizes: uniform spread, lognormal or sieve table, drawn per grain id")
    radius_spread: float = Field(0.0, ge=0, lt=1, description="uniform relative radius spread: r in r(1 +- spread)")
    sigma: Optional[float] = Field(None, gt=0, le=1, description="lognormal: standard deviation of ln r (-)")
    truncation: float = Field(3.0, gt=0, le=6, description="lognormal: ln r kept within this many sigma of the "
                                                            "median (-)")
    sieve: Optional[Sieve] = Field(None, description="sieve table: diameter bin edges and mass fractions")
    count: Optional[int] = Field(None, gt=0, description="number of grains")
    fill_height: Optional[float] = Field(None, gt=0, description="instead of count: bed height at porosity 0.43 (m)")
    material: str = Field("grain", description="name of a [materials] table")
    seed: int = Field(1, ge=0, description="random seed of the placement")

    @model_validator(mode="after")
    def _one(self):
        if (self.count is None) == (self.fill_height is None):
            raise ValueError("give exactly one of particles.count or particles.fill_height")
        d = self.distribution
        if d == "sieve":
            if self.sieve is None:
                raise ValueError('particles.distribution = "sieve" needs a [particles.sieve] table '
                                 '(diameters, mass_fractions)')
            if self.radius is not None:
                raise ValueError('particles.radius is not given with particles.distribution = "sieve": the '
                                 'sizes come from [particles.sieve]')
        elif self.radius is None:
            raise ValueError(f'particles.radius is required with particles.distribution = "{d}" '
                             f'(allowed distributions: {", ".join(DISTRIBUTIONS)})')
        if d == "lognormal" and self.sigma is None:
            raise ValueError('particles.distribution = "lognormal" needs particles.sigma (the standard '
                             'deviation of ln r, > 0)')
        for key, given, want in (("radius_spread", self.radius_spread != 0, "uniform"),
                                 ("sigma", self.sigma is not None, "lognormal"),
                                 ("sieve", self.sieve is not None, "sieve")):
            if given and d != want:
                raise ValueError(f'particles.{key} applies to particles.distribution = "{want}" only '
                                 f'(the deck has "{d}")')
        return self

    @property
    def r_min(self) -> float:
        if self.distribution == "uniform":
            return self.radius * (1 - self.radius_spread)
        if self.distribution == "lognormal":
            return self.radius * math.exp(-self.truncation * self.sigma)
        return 0.5 * min(self.sieve.bins()[0])

    @property
    def r_max(self) -> float:
        if self.distribution == "uniform":
            return self.radius * (1 + self.radius_spread)
        if self.distribution == "lognormal":
            return self.radius * math.exp(self.truncation * self.sigma)
        return 0.5 * max(self.sieve.bins()[1])

    @property
    def mean_volume(self) -> float:
        """The mean grain volume (m^3) of the distribution, by number."""
        if self.distribution == "uniform":
            return 4.0 / 3.0 * math.pi * self.radius ** 3 * (1 + 3 * self.radius_spread ** 2)
        if self.distribution == "lognormal":
            from statistics import NormalDist
            c, s, P = self.truncation, self.sigma, NormalDist().cdf
            # E[r^3] of a lognormal truncated at +- c sigma
            e3 = math.exp(4.5 * s * s) * (P(c - 3 * s) - P(-c - 3 * s)) / (P(c) - P(-c))
            return 4.0 / 3.0 * math.pi * self.radius ** 3 * e3
        lo, hi, p = self.sieve.bins()
        d3 = sum(w * (b ** 4 - a ** 4) / (4.0 * (b - a)) for a, b, w in zip(lo, hi, p))
        return math.pi / 6.0 * d3

    @property
    def nominal_radius(self) -> float:
        """One radius for the whole distribution where the code needs one: particles.radius, or
        with a sieve the radius of the mean grain volume."""
        if self.radius is not None:
            return self.radius
        return (self.mean_volume / (4.0 / 3.0 * math.pi)) ** (1.0 / 3.0)


class PairContact(_M):
    materials: tuple[str, str]
    restitution: Optional[float] = Field(None, ge=0, le=1)
    friction: Optional[float] = Field(None, ge=0)
    rolling_friction: Optional[float] = Field(None, ge=0)
    surface_energy: Optional[float] = Field(None, ge=0)


class Contact(_M):
    restitution: float = Field(0.4, ge=0, le=1, description="normal coefficient of restitution epsilon (-)")
    friction: float = Field(0.5, ge=0, description="Coulomb friction coefficient mu (-)")
    damping: Literal["calibrated", "paper"] = Field("calibrated", description="dashpot calibration")
    friction_cap: Literal["elastic", "normal"] = Field(
        "elastic", description="Coulomb limit: mu times the elastic normal force (the paper) or the total "
                               "normal force, dashpot included (LIGGGHTS, LAMMPS)")
    rolling_friction: float = Field(
        0.0, ge=0, description="rolling friction coefficient mu_r (-): an elastic-plastic rolling spring "
                               "whose torque is capped at mu_r R* F_n (LIGGGHTS' epsd2); 0: off")
    surface_energy: float = Field(
        0.0, ge=0, description="JKR work of adhesion gamma (J/m^2): JKR contacts with the pull-off force "
                               "1.5 pi gamma R*, breaking at their separation under displacement control; 0: off")
    pairs: list[PairContact] = Field(default_factory=list, description="per material pair overrides")


class Walls(_M):
    restitution: float = Field(0.0, ge=0, le=1, description="wall restitution (-)")
    friction: float = Field(0.5, ge=0, description="wall friction coefficient (-)")
    rolling_friction: Optional[float] = Field(
        None, ge=0, description="rolling friction coefficient of grain-wall contacts (-); none: contact.rolling_friction")
    surface_energy: Optional[float] = Field(
        None, ge=0, description="JKR work of adhesion of grain-wall contacts (J/m^2); none: contact.surface_energy")
    material: Optional[str] = Field(None, description="wall material; none: rigid walls")
    enabled: bool = Field(True, description="box walls present (false: open, no walls, no floor)")


class Gravity(_M):
    g: float = Field(9.8, ge=0, description="gravitational acceleration, pointing to -z (m/s^2)")


class Time(_M):
    dt: Union[float, Literal["auto"]] = Field("auto", description="time step (s) or 'auto'")
    safety: float = Field(0.2, gt=0, le=1, description="dt = safety * min(Rayleigh time, Hertz contact time / 5)")
    end: float = Field(0.5, gt=0, description="simulated time to run this stage (s)")
    adaptive: bool = Field(True, strict=True,
                           description="with dt = 'auto', in an impact: the step follows the largest closing speed of "
                                       "the contacts present (every 8 steps; down at once, up by at most 1.2 x a "
                                       "change, never above safety x the Rayleigh time); false: fixed for the stage")

    @field_validator("dt")
    @classmethod
    def _dt(cls, v):
        if v != "auto" and not v > 0:
            raise ValueError("time.dt must be > 0 s or 'auto'")
        return v


class Neighbour(_M):
    skin: float = Field(0.3, gt=0, le=2, description="Verlet skin as a fraction of the largest grain radius (-)")
    adaptive: bool = Field(True, description="list builds shrink the skin to a sixth while lists last long "
                                             "(200 steps) and grow it back when they do not (40); off under MPI")


class Output(_M):
    interval: float = Field(0.01, gt=0, description="snapshot interval (s of simulated time)")
    snapshots: bool = Field(True, description="write snapshots")
    checkpoint_interval: float = Field(0.0, ge=0, description="checkpoint every this much simulated time (s); 0: off")
    checkpoint_wall: float = Field(900.0, ge=0, description="checkpoint every this much wall-clock time (s); 0: off")
    energy_interval: Optional[float] = Field(None, gt=0, description="energy budget sampling interval (s); default: interval/10")


class Deposit(_M):
    method: Literal["sequential", "fall"] = Field(
        "sequential", description="sequential: grains dropped one by one and rolled to a stable rest "
                                  "(cratersim.packing), then relaxed under gravity; fall: a loose lattice "
                                  "that falls and settles")
    youngs_modulus: Optional[float] = Field(None, gt=0, description="method fall: softened E for the fall, ramped "
                                                                   "to the real one (Pa); none: the real E")
    settle_speed: float = Field(0.01, gt=0, description="settled when the largest grain speed is below this (m/s)")
    settle_ke: float = Field(1e-4, gt=0, description="... and mean KE per grain below this times m g r (-)")
    check_interval: float = Field(0.005, gt=0, description="how often the settling criterion is checked (s)")
    ramp_stages: int = Field(6, ge=1, le=100, description="stages of the modulus ramp from soft to real E")
    ramp_stage_time: float = Field(0.01, gt=0, description="relaxation time per ramp stage (s)")
    fall_gap: float = Field(0.2, ge=0, le=2, description="method fall: gap between placed grains as a fraction of "
                                                         "the diameter (-)")
    final_settle_time: float = Field(0.05, ge=0, description="after the last ramp stage: relax until settled, for "
                                                             "at most this long (s); still moving: exit 3")


class Projectile(_M):
    radius: float = Field(3e-3, gt=0, description="projectile radius a (m)")
    material: str = Field("projectile", description="name of a [materials] table")
    velocity: float = Field(300.0, gt=0, description="impact speed U (m/s)")
    angle: float = Field(0.0, ge=0, lt=90, description="impact angle from the vertical (degrees)")
    gap: float = Field(0.1, ge=0, description="start gap between projectile and surface, in grain radii (-)")
    height: Optional[float] = Field(None, ge=0, description="a drop: start height of the lowest point above the "
                                                            "surface (m), falling under gravity.g from velocity; "
                                                            "none: the start gap above the surface at velocity")


class Impact(_M):
    bed: str = Field(description="bed file written by `cratersim deposit` (path relative to the deck)")
    max_overlap: float = Field(0.5, gt=0, le=1, description="refuse decks whose expected projectile overlap exceeds this fraction of a grain radius")


class Guard(_M):
    max_overlap: float = Field(0.5, gt=0, le=1, description="stop when any overlap exceeds this fraction of the smaller radius (-)")
    energy_growth: float = Field(0.1, gt=0, description="stop when total energy exceeds the initial by this fraction of the initial kinetic+elastic energy plus work done (-)")


class Parallel(_M):
    reproducible: bool = Field(False, strict=True, description="one process runs the MPI engine's time loop, whose "
                               "results are bitwise those of any rank count (slower on one process; mpiexec "
                               "runs give them anyway)")


class Deck(_M):
    title: str = Field("", description="free text")
    box: Box
    particles: Particles
    materials: dict[str, Material]
    contact: Contact = Contact()
    walls: Walls = Walls()
    gravity: Gravity = Gravity()
    time: Time = Time()
    neighbour: Neighbour = Neighbour()
    output: Output = Output()
    deposit: Deposit = Deposit()
    projectile: Optional[Projectile] = None
    impact: Optional[Impact] = None
    guard: Guard = Guard()
    parallel: Parallel = Parallel()

    @model_validator(mode="after")
    def _consistency(self):
        names = set(self.materials)
        if self.particles.material not in names:
            raise ValueError(f"particles.material = {self.particles.material!r} is not a [materials] table "
                             f"(defined: {sorted(names)})")
        if self.walls.material is not None and self.walls.material not in names:
            raise ValueError(f"walls.material = {self.walls.material!r} is not a [materials] table (defined: {sorted(names)})")
        if self.projectile is not None and self.projectile.material not in names:
            raise ValueError(f"projectile.material = {self.projectile.material!r} is not a [materials] table "
                             f"(defined: {sorted(names)})")
        for p in self.contact.pairs:
            for m in p.materials:
                if m not in names:
                    raise ValueError(f"contact.pairs material {m!r} is not a [materials] table")
        rmax = self.particles.r_max
        L = self.box.size
        if min(L[0], L[1]) < 4 * rmax:
            raise ValueError(f"box.size {L} too small: each horizontal edge must hold at least 2 grains "
                             f"(>= {4 * rmax:g} m)")
        n = self.n_grains
        vgrain = self.particles.mean_volume
        if n * vgrain > RCP * L[0] * L[1] * L[2]:
            raise ValueError(f"box {L} m cannot hold {n} grains of radius {self.particles.nominal_radius:g} m: "
                             f"their volume exceeds random close packing ({RCP}) of the box; "
                             f"enlarge box.size or lower particles.count")
        return self

    @property
    def n_grains(self) -> int:
        p = self.particles
        if p.count is not None:
            return p.count
        vgrain = 4.0 / 3.0 * math.pi * p.radius ** 3 if p.distribution == "uniform" else p.mean_volume
        return max(1, int(round(0.57 * self.box.size[0] * self.box.size[1] * p.fill_height / vgrain)))

    def pair_coefficients(self, m1: str, m2: str) -> tuple[float, float]:
        e, mu = self.contact.restitution, self.contact.friction
        for p in self.contact.pairs:
            if set(p.materials) == {m1, m2}:
                e = p.restitution if p.restitution is not None else e
                mu = p.friction if p.friction is not None else mu
        return e, mu

    def pair_rolling(self, m1: str, m2: str) -> float:
        """The rolling friction coefficient mu_r of a material pair (contact.pairs overrides)."""
        mur = self.contact.rolling_friction
        for p in self.contact.pairs:
            if set(p.materials) == {m1, m2} and p.rolling_friction is not None:
                mur = p.rolling_friction
        return mur

    def pair_surface_energy(self, m1: str, m2: str) -> float:
        """The JKR work of adhesion gamma of a material pair (contact.pairs overrides)."""
        g = self.contact.surface_energy
        for p in self.contact.pairs:
            if set(p.materials) == {m1, m2} and p.surface_energy is not None:
                g = p.surface_energy
        return g

    @property
    def wall_surface_energy(self) -> float:
        """The grain-wall JKR work of adhesion (walls.surface_energy, else contact's)."""
        w = self.walls.surface_energy
        return self.contact.surface_energy if w is None else w

    @property
    def cohesive(self) -> bool:
        """Whether any contact has JKR adhesion."""
        return (self.contact.surface_energy > 0 or (self.walls.surface_energy or 0) > 0
                or any((p.surface_energy or 0) > 0 for p in self.contact.pairs))

    @property
    def wall_rolling(self) -> float:
        """The grain-wall rolling friction coefficient (walls.rolling_friction, else contact's)."""
        w = self.walls.rolling_friction
        return self.contact.rolling_friction if w is None else w


# ---- loading -----------------------------------------------------------------------------

def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # bare string


def apply_overrides(data: dict, overrides: list[str], source: str = "--set") -> dict:
    data = copy.deepcopy(data)
    for ov in overrides or []:
        if "=" not in ov:
            raise DeckError(f"{source} {ov!r}: expected KEY.PATH=VALUE, e.g. --set contact.friction=0.3")
        key, val = ov.split("=", 1)
        parts = [p for p in key.strip().split(".") if p]
        if not parts:
            raise DeckError(f"{source} {ov!r}: empty key")
        node = data
        for p in parts[:-1]:
            if p not in node:
                node[p] = {}
            if not isinstance(node[p], dict):
                raise DeckError(f"{source} {ov!r}: {p!r} is a value, not a table")
            node = node[p]
        node[parts[-1]] = _parse_value(val.strip())
    return data


def deep_merge(base: dict, top: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def read_toml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise DeckError(f"{path}: no such deck file")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise DeckError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise DeckError(f"{path}: not a text file") from None


def _format_errors(exc: ValidationError, source: str) -> str:
    lines = [f"{source}: invalid deck ({exc.error_count()} problem{'s' if exc.error_count() > 1 else ''}):"]
    for err in exc.errors():
        loc = ".".join(str(x) for x in err["loc"]) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            parent = err["loc"][:-1]
            allowed = _allowed_keys(parent)
            msg = f"unknown key; allowed here: {', '.join(allowed)}" if allowed else "unknown key"
        elif err["type"] == "missing":
            msg = "required key is missing"
        lines.append(f"  {loc}: {msg} (got {err.get('input')!r})" if err["type"] != "missing" else f"  {loc}: {msg}")
    return "\n".join(lines)


def _allowed_keys(loc) -> list[str]:
    model: Any = Deck
    for part in loc:
        if isinstance(part, int):
            continue
        field = getattr(model, "model_fields", {}).get(part)
        if field is None:
            if model is Deck or not hasattr(model, "model_fields"):
                return []
            return []
        ann = field.annotation
        sub = _model_in(ann)
        if sub is None:
            return []
        model = sub
    return sorted(getattr(model, "model_fields", {}))


def _model_in(ann):
    import typing
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for a in typing.get_args(ann):
        m = _model_in(a)
        if m is not None:
            return m
    return None


def validate(data: dict, source: str = "deck") -> Deck:
    try:
        return Deck.model_validate(data)
    except ValidationError as exc:
        raise DeckError(_format_errors(exc, source)) from None


def load_deck(path: str | Path, overrides: list[str] | None = None) -> tuple[Deck, dict]:
    """Read, override and validate a deck.  An impact deck's [impact].bed deck is merged below it."""
    path = Path(path)
    data = apply_overrides(read_toml(path), overrides or [])
    return validate(data, str(path)), data


def to_toml(data: dict) -> str:
    """Minimal TOML writer for the resolved deck (tables, scalars, arrays, arrays of tables)."""
    out: list[str] = []

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if v is None:
            return None
        raise TypeError(v)

    def table(prefix, d):
        scal = {k: v for k, v in d.items() if not isinstance(v, dict) and not (isinstance(v, list) and v and isinstance(v[0], dict))}
        subs = {k: v for k, v in d.items() if isinstance(v, dict)}
        arrs = {k: v for k, v in d.items() if isinstance(v, list) and v and isinstance(v[0], dict)}
        if prefix and scal:
            out.append(f"[{prefix}]")
        for k, v in scal.items():
            s = val(v)
            if s is not None:
                out.append(f"{k} = {s}")
        if scal:
            out.append("")
        for k, v in subs.items():
            table(f"{prefix}.{k}" if prefix else k, v)
        for k, lst in arrs.items():
            for item in lst:
                out.append(f"[[{prefix}.{k}]]" if prefix else f"[[{k}]]")
                for kk, vv in item.items():
                    s = val(vv)
                    if s is not None:
                        out.append(f"{kk} = {s}")
                out.append("")

    table("", data)
    return "\n".join(out)


#: tables a bed passes on to the impact deck that names it (the rest is the impact deck's own)
INHERITED_FROM_BED = ("box", "particles", "materials", "contact", "walls", "gravity", "neighbour", "guard",
                      "parallel")


def bed_deck_data(bed_path: Path) -> dict:
    from .io.files import open_cratersim
    from .errors import FileFormatError
    try:
        f = open_cratersim(bed_path, kinds=("bed",))
    except FileFormatError as exc:
        raise DeckError(f"impact.bed: {exc}") from None
    with f:
        text = f.attrs["deck"]
    return tomllib.loads(text)


def load_deck_any(path: str | Path, overrides: list[str] | None = None) -> tuple[Deck, str]:
    """Load and validate a bed or impact deck.  An impact deck ([impact].bed) inherits the bed's
    tables INHERITED_FROM_BED, under its own values.  Returns the deck and its resolved TOML text.
    The physical refusals (a deck that validates but cannot run) are stages.check's."""
    path = Path(path)
    data = apply_overrides(read_toml(path), overrides or [])
    imp = data.get("impact")
    if isinstance(imp, dict) and isinstance(imp.get("bed"), str):
        bed = Path(imp["bed"])
        if not bed.is_absolute():
            bed = (path.parent / bed)
        if not bed.exists():
            raise DeckError(f"{path}: impact.bed = {imp['bed']!r}: no such bed file ({bed}); "
                            f"make it with `cratersim deposit BED_DECK -o {imp['bed']}`")
        base = {k: v for k, v in bed_deck_data(bed).items() if k in INHERITED_FROM_BED}
        data = deep_merge(base, data)
        data["impact"]["bed"] = str(bed.resolve())
        if "projectile" not in data:
            data["projectile"] = {}
    deck = validate(data, str(path))
    return deck, to_toml(deck.model_dump(mode="json", exclude_none=True))
