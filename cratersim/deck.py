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


class Particles(_M):
    radius: float = Field(gt=0, description="grain radius (m)")
    radius_spread: float = Field(0.0, ge=0, lt=1, description="uniform relative radius spread: r in r(1 +- spread)")
    count: Optional[int] = Field(None, gt=0, description="number of grains")
    fill_height: Optional[float] = Field(None, gt=0, description="instead of count: bed height at porosity 0.43 (m)")
    material: str = Field("grain", description="name of a [materials] table")
    seed: int = Field(1, ge=0, description="random seed of the placement")

    @model_validator(mode="after")
    def _one(self):
        if (self.count is None) == (self.fill_height is None):
            raise ValueError("give exactly one of particles.count or particles.fill_height")
        return self


class PairContact(_M):
    materials: tuple[str, str]
    restitution: Optional[float] = Field(None, ge=0, le=1)
    friction: Optional[float] = Field(None, ge=0)


class Contact(_M):
    restitution: float = Field(0.4, ge=0, le=1, description="normal coefficient of restitution epsilon (-)")
    friction: float = Field(0.5, ge=0, description="Coulomb friction coefficient mu (-)")
    damping: Literal["calibrated", "paper"] = Field("calibrated", description="dashpot calibration")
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

    @field_validator("dt")
    @classmethod
    def _dt(cls, v):
        if v != "auto" and not v > 0:
            raise ValueError("time.dt must be > 0 s or 'auto'")
        return v


class Neighbour(_M):
    skin: float = Field(0.3, gt=0, le=2, description="Verlet skin as a fraction of the largest grain radius (-)")


class Output(_M):
    interval: float = Field(0.01, gt=0, description="snapshot interval (s of simulated time)")
    snapshots: bool = Field(True, description="write snapshots")
    checkpoint_interval: float = Field(0.0, ge=0, description="checkpoint every this much simulated time (s); 0: off")
    checkpoint_wall: float = Field(900.0, ge=0, description="checkpoint every this much wall-clock time (s); 0: off")
    energy_interval: Optional[float] = Field(None, gt=0, description="energy budget sampling interval (s); default: interval/10")


class Deposit(_M):
    youngs_modulus: Optional[float] = Field(None, gt=0, description="softened E for the fall (Pa); none: the real E")
    settle_speed: float = Field(0.01, gt=0, description="settled when the largest grain speed is below this (m/s)")
    settle_ke: float = Field(1e-4, gt=0, description="... and mean KE per grain below this times m g r (-)")
    check_interval: float = Field(0.005, gt=0, description="how often the settling criterion is checked (s)")
    ramp_stages: int = Field(6, ge=1, le=100, description="stages of the modulus ramp from soft to real E")
    ramp_stage_time: float = Field(0.01, gt=0, description="relaxation time per ramp stage (s)")
    fall_gap: float = Field(0.2, ge=0, le=2, description="gap between placed grains as a fraction of the diameter (-)")


class Projectile(_M):
    radius: float = Field(3e-3, gt=0, description="projectile radius a (m)")
    material: str = Field("projectile", description="name of a [materials] table")
    velocity: float = Field(300.0, gt=0, description="impact speed U (m/s)")
    angle: float = Field(0.0, ge=0, lt=90, description="impact angle from the vertical (degrees)")
    gap: float = Field(0.1, ge=0, description="start gap between projectile and surface, in grain radii (-)")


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
        rmax = self.particles.radius * (1 + self.particles.radius_spread)
        L = self.box.size
        if min(L[0], L[1]) < 4 * rmax:
            raise ValueError(f"box.size {L} too small: each horizontal edge must hold at least 2 grains "
                             f"(>= {4 * rmax:g} m)")
        n = self.n_grains
        vgrain = 4.0 / 3.0 * math.pi * self.particles.radius ** 3 * (1 + 3 * self.particles.radius_spread ** 2)
        if n * vgrain > RCP * L[0] * L[1] * L[2]:
            raise ValueError(f"box {L} m cannot hold {n} grains of radius {self.particles.radius:g} m: "
                             f"their volume exceeds random close packing ({RCP}) of the box; "
                             f"enlarge box.size or lower particles.count")
        return self

    @property
    def n_grains(self) -> int:
        p = self.particles
        if p.count is not None:
            return p.count
        vgrain = 4.0 / 3.0 * math.pi * p.radius ** 3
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
    return deck, to_toml(deck.model_dump(mode="json", exclude_none=True))
