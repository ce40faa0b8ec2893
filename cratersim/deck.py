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

    @field_validator("size")
    @classmethod
    def _pos(cls, v):
        if any(x <= 0 for x in v):
            raise ValueError("every box edge must be > 0 m")
        return v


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


class Contact(_M):
    restitution: float = Field(0.4, ge=0, le=1, description="normal coefficient of restitution epsilon (-)")
    friction: float = Field(0.5, ge=0, description="Coulomb friction coefficient mu (-)")
    damping: Literal["calibrated", "paper"] = Field("calibrated", description="dashpot calibration")
    friction_cap: Literal["elastic", "normal"] = Field(
        "elastic", description="Coulomb limit: mu times the elastic normal force (the paper) or the total "
                               "normal force, dashpot included (LIGGGHTS, LAMMPS)")
    pairs: list[PairContact] = Field(default_factory=list, description="per material pair overrides")


class Walls(_M):
    restitution: float = Field(0.0, ge=0, le=1, description="wall restitution (-)")
    friction: float = Field(0.5, ge=0, description="wall friction coefficient (-)")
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
INHERITED_FROM_BED = ("box", "particles", "materials", "contact", "walls", "gravity", "neighbour", "guard")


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
    """Load a bed or impact deck.  An impact deck ([impact].bed) inherits the bed's tables
    INHERITED_FROM_BED, under its own values.  Returns the deck and its resolved TOML text."""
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
    if deck.impact is None:
        refuse_unrunnable_bed(deck)  # an impact deck is checked against its bed by the impact stage
    return deck, to_toml(deck.model_dump(mode="json", exclude_none=True))


# ---- decks that validate but cannot run ------------------------------------------------------
# Each refusal names the key, says why the run would fail or come out wrong, and what to change
# (man/cratersim.1, STABILITY).  Bed decks are checked here, from load_deck_any, so that `check`
# and `deposit` refuse alike; impact decks by stages.impact.refuse_impact, which needs the bed.

#: alpha x time.safety above which a normal dashpot is too stiff for the automatic time step:
#: the solver books the dashpot's work with a predicted full-step velocity, so the energy budget
#: of a head-on grain pair is off by 2 % at 0.6, 11 % at 1.5 and 25 % at 2.15 (restitution 0)
DASHPOT_SAFETY_LIMIT = 0.6
#: largest predicted (eta_n / m*) dt of a contact pressed by the bed's own weight: the explicit
#: dashpot is unstable near 2 (a 200-grain bed at 100 g blew up at a measured 1.8)
STATIC_DASHPOT_LIMIT = 1.5
#: ... and what the time.safety a refusal recommends brings it down to
STATIC_DASHPOT_TARGET = 1.0


def _ceil2(x: float) -> float:
    """x rounded up to two significant digits (a bound the user can type)."""
    if x <= 0 or not math.isfinite(x):
        return x
    p = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.ceil(x / p - 1e-9) * p


def _floor2(x: float) -> float:
    if x <= 0 or not math.isfinite(x):
        return x
    p = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.floor(x / p + 1e-9) * p


def _restitution_key(deck: "Deck", m1: str, m2: str) -> str:
    for i, p in enumerate(deck.contact.pairs):
        if set(p.materials) == {m1, m2} and p.restitution is not None:
            return f"contact.pairs[{i}].restitution"
    return "contact.restitution"


def _restitution_for_alpha(alpha: float, model: str) -> float:
    """The restitution whose dashpot multiplier is alpha (the inverse of damping_alpha)."""
    from .physics.contact import restitution_of_alpha
    if model == "paper":
        if alpha >= 2.0:
            return 0.0
        return math.exp(-math.pi / math.sqrt((2.0 / alpha) ** 2 - 1.0))
    return restitution_of_alpha(alpha)


def refuse_stiff_dashpots(deck: "Deck", partners: list[str]) -> None:
    """Grain-grain (and grain-projectile) normal dashpots too stiff for the automatic time step."""
    if deck.time.dt != "auto":
        return  # a hand-set dt is the user's: the guards watch it
    from .physics.contact import damping_alpha
    s = deck.time.safety
    g = deck.particles.material
    for other in partners:
        e, _ = deck.pair_coefficients(g, other)
        a = damping_alpha(e, deck.contact.damping)
        if a * s <= DASHPOT_SAFETY_LIMIT:
            continue
        key = _restitution_key(deck, g, other)
        e_min = _ceil2(_restitution_for_alpha(DASHPOT_SAFETY_LIMIT / s, deck.contact.damping))
        which = "grain-grain" if other == g else f"grain-{other}"
        alt = ', or contact.damping = "paper"' if deck.contact.damping == "calibrated" and 2.0 * s <= DASHPOT_SAFETY_LIMIT else ""
        raise DeckError(
            f"{key} = {e:g} ({which} contacts, {deck.contact.damping} damping): its normal dashpot "
            f"(alpha = {a:.3g}) is too stiff for the automatic time step at time.safety = {s:g} "
            f"(alpha x safety = {a * s:.2f} > {DASHPOT_SAFETY_LIMIT}): the solver books the dashpot's "
            f"work with a predicted velocity, so the energy budget of every collision would be off by "
            f"up to {'25' if a * s > 1.5 else '11' if a * s > 0.9 else '4'} % and the energy guard would "
            f"see energy appear from nowhere. Set time.safety <= {_floor2(DASHPOT_SAFETY_LIMIT / a):.2g}, "
            f"or {key} >= {e_min:.2g}{alt}.")


def static_dashpot_numbers(deck: "Deck", tables, n: int, r: float, dt: float, g: float) -> list:
    """Predicted (eta_n / m*) dt of the contacts that carry the bed's weight.

    n grains of radius r on the floor of the box: mean floor force f = n m g / n_floor
    (n_floor = the grains of one layer at areal fraction 0.55), twice that on the most loaded
    floor contact (force chains), f on a grain-grain contact of the bottom layer; each pressed
    to its Hertz overlap, where the secant stiffness is k_n = K^(2/3) f^(1/3).
    Returns [(number, contacts, restitution key, restitution)].
    """
    if g <= 0 or not deck.walls.enabled:
        return []
    L = deck.box.size
    m = 4.0 / 3.0 * math.pi * r ** 3 * float(tables.rho[0])
    n_floor = max(1.0, min(float(n), 0.55 * L[0] * L[1] / (math.pi * r * r)))
    f = n * m * g / n_floor
    out = []
    K = 4.0 / 3.0 * float(tables.estw[0]) * math.sqrt(r)
    kn = K ** (2.0 / 3.0) * (2.0 * f) ** (1.0 / 3.0)
    out.append((float(tables.alphw[0, 0]) * math.sqrt(kn / m) * dt, "floor", "walls.restitution",
                deck.walls.restitution))
    K = 4.0 / 3.0 * float(tables.est[0, 0]) * math.sqrt(0.5 * r)
    kn = K ** (2.0 / 3.0) * f ** (1.0 / 3.0)
    e, _ = deck.pair_coefficients(deck.particles.material, deck.particles.material)
    out.append((float(tables.alph[0, 0, 0]) * math.sqrt(kn / (0.5 * m)) * dt, "grain-grain",
                _restitution_key(deck, deck.particles.material, deck.particles.material), e))
    return out


def refuse_static_load(deck: "Deck", stages: list) -> None:
    """stages: [(tables, n, r, dt, label)].  Refuse when the bed's weight makes a dashpot unstable."""
    if deck.time.dt != "auto":
        return
    worst = None
    for tables, n, r, dt, label in stages:
        for num, where, key, e in static_dashpot_numbers(deck, tables, n, r, dt, deck.gravity.g):
            if worst is None or num > worst[0]:
                worst = (num, where, key, e, dt, label, float(tables.E[0]))
    if worst is None or worst[0] <= STATIC_DASHPOT_LIMIT:
        return
    num, where, key, e, dt, label, E = worst
    s = deck.time.safety
    raise DeckError(
        f"gravity.g = {deck.gravity.g:g} m/s^2: the bed's own weight presses the {where} contacts so hard "
        f"that the automatic time step of {label} (dt = {dt:.3g} s at E = {E:.3g} Pa) does not resolve their "
        f"dashpot ({key} = {e:g}): (eta_n / m*) dt = {num:.2f} predicted, and the explicit dashpot is "
        f"unstable near 2, so the run would blow up once the bed is pressed (exit 3). The automatic dt "
        f"only looks at collisions, not at the static load. Set time.safety <= "
        f"{_floor2(s * STATIC_DASHPOT_TARGET / num):.2g} (now {s:g}), or a lower gravity.g.")


def refuse_unrunnable_bed(deck: "Deck") -> None:
    """A bed deck that validates but whose deposit cannot run, or would write a wrong bed."""
    from .physics.tables import build_tables, material_names
    from .physics.timestep import time_step
    from .physics.contact import hertz_peak_overlap
    from .stages.deposit import plan
    d, p, g = deck.deposit, deck.particles, deck.gravity.g
    r = p.nominal_radius
    # 1. the grains must fall before the first settling check, or the placement is the "bed"
    ci = d.check_interval
    if g * ci < d.settle_speed and 0.5 * g * ci * ci < d.settle_ke * r:
        t_need = min(d.settle_speed / g, math.sqrt(2.0 * d.settle_ke * r / g)) if g > 0 else math.inf
        fix = (f"raise deposit.check_interval to at least {_ceil2(2.0 * t_need):.2g} s, or deposit at a larger g "
               f"and give the impact deck its own [gravity] g = {g:g}" if g > 0 else
               "deposit at g > 0 and give the impact deck its own [gravity] g = 0")
        raise DeckError(
            f"gravity.g = {g:g} m/s^2 is too weak for a deposit checked every deposit.check_interval = {ci:g} s: "
            f"grains released from rest are still in free fall at the first settling check (speed "
            f"{g * ci:.3g} m/s < deposit.settle_speed = {d.settle_speed:g} m/s, kinetic energy < "
            f"deposit.settle_ke m g r), so the deposit would stop there and write the loose placement "
            f"lattice as a settled bed; {fix}.")
    if not deck.walls.enabled:
        raise DeckError(
            "walls.enabled = false: a deposit without walls has no floor to pour the bed onto; the grains "
            "would fall for ever and the free-falling placement would be written as the bed. Keep "
            "walls.enabled = true for the deposit.")
    # 2. equal grains placed exactly touching: a simple cubic lattice that never falls
    if d.method == "fall" and d.fall_gap == 0 and p.distribution == "uniform" and p.radius_spread == 0:
        raise DeckError(
            "deposit.fall_gap = 0 with particles.radius_spread = 0 places equal grains exactly touching, "
            "in a simple cubic lattice with no room to jitter: nothing breaks its symmetry, it stands as "
            "placed (porosity 0.48) and passes the settling check without falling. Set deposit.fall_gap > 0 "
            "(default 0.2; 0.01 is enough) or particles.radius_spread > 0.")
    names = material_names(deck)
    # 3. grain-grain dashpots too stiff for the automatic dt
    refuse_stiff_dashpots(deck, [p.material])
    pl = plan(deck)
    rmin = float(pl["radii"].min())
    # 4. the fall: landing at the largest expected speed must stay within the overlap guard
    tf = pl["tables_fall"]
    m = 4.0 / 3.0 * math.pi * rmin ** 3 * float(tf.rho[0])
    v = pl["v_max"]
    ratios = [(hertz_peak_overlap(0.5 * m, 0.5 * rmin, float(tf.est[0, 0]), v) / rmin, "on a grain")]
    if deck.walls.enabled:
        ratios.append((hertz_peak_overlap(m, rmin, float(tf.estw[0]), v) / rmin, "on the floor"))
    ratio, where = max(ratios)
    lim = deck.guard.max_overlap
    if ratio > lim:
        E_fall = float(tf.E[0])
        key = "deposit.youngs_modulus" if pl["E_fall"] else f"materials.{p.material}.youngs_modulus"
        raise DeckError(
            f"{key} = {E_fall:.3g} Pa is too soft for this fall: a grain landing {where} at the largest "
            f"expected speed, {v:.3g} m/s (free fall from {pl['fall_top']:.3g} m at gravity.g = {g:g}), "
            f"would overlap {ratio:.2f} of its radius, above guard.max_overlap = {lim:g}, and the guard "
            f"would stop the fall. Set {key} >= {_ceil2(1.2 * E_fall * (ratio / lim) ** 2.5):.2g} Pa, or "
            f"lower gravity.g, particles.count or deposit.fall_gap.")
    # 5. the settled bed's weight and the dashpots, at every modulus the deposit steps with
    n = pl["n"]
    rmean = float(pl["radii"].mean())
    stages = [(tf, n, rmean, pl["limits_fall"].dt, "the fall")]
    E_real = deck.materials[p.material].youngs_modulus
    if pl["E_fall"] and pl["E_fall"] != E_real:
        ns = d.ramp_stages
        for k in range(1, ns + 1):
            Ek = pl["E_fall"] * (E_real / pl["E_fall"]) ** (k / ns)
            tk = build_tables(deck, names, {p.material: Ek} if k < ns else {})
            dtk = time_step(deck, tk, 0, rmin, max(d.settle_speed, 0.1)).dt
            stages.append((tk, n, rmean, dtk, f"ramp stage {k}/{ns}"))
    refuse_static_load(deck, stages)
