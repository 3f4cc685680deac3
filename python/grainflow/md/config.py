"""The MD configuration: `MDConfig` (the box, the gas, the potential on the cells, a held
obstacle), its TOML form, its checks, and `dataset_config` (the configuration a measured
Dataset was made with).

Units: m = sigma = 1 and T_init = 1 by default (docs/conventions.md).
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from dataclasses import fields as dc_fields

import numpy as np

from ..errors import (
    GrainflowInputError,
)
from ..potentials import NAMED_POTENTIALS, named_potential
from ..validation import check_memory, field_array, finite, integer, path_of, positive
from .cells import CellGrid, discretise_potential


@dataclass(frozen=True)
class MDConfig:
    """Parameters of one simulation (the TOML keys are these field names).

    The dimension follows from `lengths`: (Lx, Ly) for hard disks, (Lx, Ly, Lz) for
    hard spheres. potential: "two-mode" (2D, W = -w0 [cos(2 pi x/Lx) + cos(2 pi y/Ly)],
    Eq. Wpart), "three-mode" (3D, W = -w0 [cos(2 pi x/Lx) + cos(2 pi y/Ly) +
    cos(2 pi z/Lz)]), "none", a callable W(x, y[, z]) sampled at the cell centres, or an
    array of cell values of the grid's shape; `potential_file` (.npy or .nc) overrides it.
    The default potential is the mode potential of the dimension.

    obstacle: an optional fixed sphere (disk in 2D), the held intruder of self-phoresis:
    {"centre": [x, y(, z)], "radius": R, "rule": "bounce_back" | "specular" | "diffuse"}, R the
    distance of closest approach of a particle's centre; particles are placed outside it,
    and the engine records the impulses it receives (`Simulation.obstacle()`). The number
    density is then N over the free volume (the box minus the obstacle). The diffuse rule
    re-emits grains thermally at the wall's "temperature" (required with it). An optional
    "wall_layer" = {"radii": [...], "n_theta": k} makes every realisation measure the gas layer
    around it (`Simulation.measure_wall_layer`: control spheres of those radii, k polar bins).
    """

    n_particles: int
    lengths: tuple[float, ...]
    alpha: float = 0.85
    delta: float = 0.1643
    potential: object = None
    w0: float = 2.0
    potential_file: str | None = None
    cell_size: float = 1.0
    t_init: float = 1.0
    mass: float = 1.0
    diameter: float = 1.0
    block: float = 100.0
    #: optional: the intended number density, checked against n_particles / (free volume)
    density: float | None = None
    obstacle: dict | None = None

    #: the obstacle's surface rules: bounce-back (no slip), specular (perfect slip) and
    #: diffuse (thermal re-emission at the wall's temperature)
    OBSTACLE_RULES = ("bounce_back", "specular", "diffuse")

    def __post_init__(self):
        n = integer("n_particles", self.n_particles, minimum=1)
        # ~200 bytes a particle (state, event records, tree): refuse before anything is sized by it
        check_memory("n_particles", 200.0 * n, f"{n} particles")
        if isinstance(self.lengths, str | bytes) or not hasattr(self.lengths, "__len__") \
                or len(self.lengths) not in (2, 3):
            raise GrainflowInputError(f"lengths must be (Lx, Ly) or (Lx, Ly, Lz), got {self.lengths!r}")
        object.__setattr__(self, "lengths", tuple(positive(f"lengths[{i}]", v) for i, v in enumerate(self.lengths)))
        dim = self.dim
        if self.potential is None:
            object.__setattr__(self, "potential", "two-mode" if dim == 2 else "three-mode")
        alpha = finite("alpha", self.alpha)
        if not 0 < alpha <= 1:
            raise GrainflowInputError(f"alpha must lie in (0, 1], got {alpha}")
        if finite("delta", self.delta) < 0:
            raise GrainflowInputError(f"delta must be >= 0, got {self.delta}")
        for name in ("cell_size", "t_init", "mass", "diameter", "block"):
            positive(name, getattr(self, name))
        finite("w0", self.w0)
        if isinstance(self.potential, str):
            if self.potential not in NAMED_POTENTIALS:
                raise GrainflowInputError(f"potential must be one of {tuple(NAMED_POTENTIALS)}, a callable or an "
                                          f"array, got {self.potential!r}")
            needs = NAMED_POTENTIALS[self.potential]
            if needs is not None and needs != dim:
                raise GrainflowInputError(f"potential {self.potential!r} is {needs}D, but lengths "
                                          f"{self.lengths} make a {dim}D box")
        if self.potential_file is not None:  # read when the cells are filled; its type is checked now
            object.__setattr__(self, "potential_file", str(path_of("potential_file", self.potential_file)))
        if self.obstacle is not None:
            object.__setattr__(self, "obstacle", self._checked_obstacle(self.obstacle))
        if not isinstance(self.potential, str) and not callable(self.potential):
            # our own read-only copy: editing the caller's array later must not change the config
            values = field_array("potential", self.potential, ndim=(dim,), min_points=1)
            if values.shape != self.grid.shape:
                raise GrainflowInputError(f"potential has shape {values.shape}, not the cell grid's "
                                          f"{self.grid.shape} (lengths {self.lengths}, cell_size {self.cell_size})")
            values = values.copy()
            values.flags.writeable = False
            object.__setattr__(self, "potential", values)
        if self.density is not None:
            want = positive("density", self.density) * self.free_volume
            if abs(want - self.n_particles) > 0.5:
                box = " x ".join(f"{v:g}" for v in self.lengths)
                raise GrainflowInputError(
                    f"inconsistent configuration: density {self.density:g} in a {box} box needs about "
                    f"{round(want)} particles, not n_particles = {self.n_particles}")
        grid = self.grid  # validates cell_size against the box and the diameter
        if min(grid.shape) < 4:
            raise GrainflowInputError(f"need at least 4 cells per axis, got {' x '.join(map(str, grid.shape))}")
        if self.packing_fraction > self.MAX_PACKING[dim]:
            word = "area" if dim == 2 else "volume"
            raise GrainflowInputError(f"{word} fraction {self.packing_fraction:.3f} is too high for random "
                                      f"insertion (> {self.MAX_PACKING[dim]})")

    def _checked_obstacle(self, ob) -> dict:
        if not isinstance(ob, Mapping):
            raise GrainflowInputError(f"obstacle must be a table with centre, radius and rule, got {ob!r}")
        unknown = set(ob) - {"centre", "radius", "rule", "temperature", "wall_layer"}
        if unknown:
            raise GrainflowInputError(f"unknown obstacle keys: {', '.join(sorted(unknown))} "
                                      "(known: centre, radius, rule, temperature, wall_layer)")
        centre = ob.get("centre")
        if not isinstance(centre, list | tuple | np.ndarray) or len(centre) != self.dim:
            raise GrainflowInputError(f"obstacle centre must hold {self.dim} coordinates, got {centre!r}")
        centre = [finite(f"obstacle centre[{k}]", c) for k, c in enumerate(centre)]
        for k, (c, length) in enumerate(zip(centre, self.lengths, strict=True)):
            if not 0 <= c < length:
                raise GrainflowInputError(f"obstacle centre[{k}] = {c:g} is outside the box [0, {length:g})")
        if "radius" not in ob:
            raise GrainflowInputError("obstacle needs a radius (the closest approach of a particle's centre)")
        radius = positive("obstacle radius", ob["radius"])
        if 2 * radius + self.diameter >= min(self.lengths):
            raise GrainflowInputError(f"an obstacle of radius {radius:g} does not fit the box (need 2 radius + "
                                      f"diameter < {min(self.lengths):g})")
        rule = ob.get("rule", "bounce_back")
        if not isinstance(rule, str) or rule not in self.OBSTACLE_RULES:
            raise GrainflowInputError(f"obstacle rule must be one of {self.OBSTACLE_RULES}, got {rule!r}")
        checked: dict = {"centre": centre, "radius": float(radius), "rule": rule}
        # the optional keys only when given: the configurations (and stores) of before stay the same
        if rule == "diffuse":
            if ob.get("temperature") is None:
                raise GrainflowInputError("a diffuse obstacle needs its wall temperature: obstacle temperature")
            checked["temperature"] = positive("obstacle temperature", ob["temperature"])
        elif ob.get("temperature") is not None:
            raise GrainflowInputError(f"obstacle temperature is for the diffuse rule only, not {rule!r}")
        if ob.get("wall_layer") is not None:
            checked["wall_layer"] = self._checked_wall_layer(ob["wall_layer"], radius)
        return checked

    def _checked_wall_layer(self, wl, radius: float) -> dict:
        """The wall layer's spheres and polar bins, checked as the engine will."""
        if not isinstance(wl, Mapping) or set(wl) - {"radii", "n_theta"} or "radii" not in wl:
            raise GrainflowInputError(f"obstacle wall_layer must be a table {{radii = [...], n_theta = k}}, got {wl!r}")
        radii = [finite(f"obstacle wall_layer radii[{k}]", r) for k, r in enumerate(wl["radii"])]
        if not 1 <= len(radii) <= 64 or radii[0] <= radius or any(b <= a for a, b in zip(radii, radii[1:], strict=False)):
            raise GrainflowInputError(f"obstacle wall_layer radii must be 1 to 64 increasing radii beyond the "
                                      f"obstacle's radius {radius:g}, got {radii}")
        room = min(self.lengths) / 2 - 0.5 * self.cell_size * math.sqrt(self.dim)
        if radii[-1] > room:
            raise GrainflowInputError(f"obstacle wall_layer radii must stay within {room:g} of the centre (half "
                                      f"the box less half a cell's diagonal), got {radii[-1]:g}")
        n_theta = integer("obstacle wall_layer n_theta", wl.get("n_theta", 18), minimum=1)
        if n_theta > 360:
            raise GrainflowInputError(f"obstacle wall_layer n_theta must be at most 360, got {n_theta}")
        return {"radii": radii, "n_theta": n_theta}

    @property
    def obstacle_volume(self) -> float:
        """Volume (area in 2D) the obstacle takes from the particles' centres."""
        if self.obstacle is None:
            return 0.0
        r = self.obstacle["radius"]
        return math.pi * r**2 if self.dim == 2 else 4.0 / 3.0 * math.pi * r**3

    @property
    def free_volume(self) -> float:
        """The volume open to the particles' centres: the box minus the obstacle."""
        return self.volume - self.obstacle_volume

    #: densest packing fraction random sequential insertion is asked to reach
    MAX_PACKING = {2: 0.5, 3: 0.3}

    @property
    def dim(self) -> int:
        return len(self.lengths)

    @property
    def volume(self) -> float:
        return float(np.prod(self.lengths))

    @property
    def packing_fraction(self) -> float:
        """Area (2D) or volume (3D) fraction of the particles."""
        per_particle = math.pi * self.diameter**2 / 4 if self.dim == 2 else math.pi * self.diameter**3 / 6
        return self.n_particles * per_particle / self.volume

    @property
    def grid(self) -> CellGrid:
        return CellGrid(*self.lengths, cell_size=self.cell_size, diameter=self.diameter)

    @property
    def number_density(self) -> float:
        return self.n_particles / self.free_volume

    def state_bytes(self) -> int:
        """Bytes of the engine state this configuration needs (what `Simulation.memory()`
        reports once it is built): per cell the list head (4), the potential (8), the open
        block and the totals of D + 2 quantities (8 each) and their block spread (f32);
        per particle the aligned records (2D 64 + 32, 3D 128 + 64) and the event tree
        (12 bytes per node, two nodes per leaf of a power-of-two tree)."""
        q = self.dim + 2
        cells = math.prod(self.grid.shape)
        per_cell = 4 + 8 + 2 * 8 * q + 4 * q
        records = 64 + 32 if self.dim == 2 else 128 + 64
        leaves = 1 << max(self.n_particles - 1, 0).bit_length()
        return cells * per_cell + self.n_particles * records + 2 * leaves * 12

    def cell_values(self) -> np.ndarray:
        """The piecewise-constant potential: W at the cell centres."""
        grid = self.grid
        if self.potential_file is not None:
            from ..io import load_potential
            values, _ = load_potential(self.potential_file)
            return discretise_potential(np.asarray(values, dtype=float), grid)
        if isinstance(self.potential, str):
            if self.potential == "none":
                return np.zeros(grid.shape)
            return discretise_potential(named_potential(self.potential, self.lengths, self.w0), grid)
        return discretise_potential(self.potential, grid)

    @classmethod
    def from_mapping(cls, data: Mapping) -> "MDConfig":
        if not isinstance(data, Mapping):
            raise GrainflowInputError(f"an MD configuration must be a table of keys, got {type(data).__name__}")
        known = {f.name for f in dc_fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise GrainflowInputError(f"unknown MD configuration keys: {', '.join(sorted(unknown))}")
        data = dict(data)
        if "lengths" in data:
            if not isinstance(data["lengths"], list | tuple):
                raise GrainflowInputError(f"lengths must be a list [Lx, Ly] or [Lx, Ly, Lz], got {data['lengths']!r}")
            data["lengths"] = tuple(data["lengths"])
        try:
            return cls(**data)
        except TypeError as exc:
            raise GrainflowInputError(f"bad MD configuration: {exc}") from None

    @classmethod
    def from_toml(cls, path) -> "MDConfig":
        path = path_of("path", path)
        if path.is_dir():
            raise GrainflowInputError(f"configuration file {str(path)!r} is a directory, not a TOML file")
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise GrainflowInputError(f"configuration file {str(path)!r} does not exist") from None
        except UnicodeDecodeError as exc:  # a binary file: TOML is UTF-8 text
            raise GrainflowInputError(f"configuration file {str(path)!r} is not a TOML text file (not UTF-8: "
                                      f"{exc.reason} at byte {exc.start})") from None
        except tomllib.TOMLDecodeError as exc:
            raise GrainflowInputError(f"{str(path)!r} is not valid TOML: {exc}") from None
        except OSError as exc:
            raise GrainflowInputError(f"configuration file {str(path)!r} cannot be read: {exc.strerror}") from None
        return cls.from_mapping(data)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["lengths"] = list(self.lengths)
        if not isinstance(self.potential, str):
            d["potential"] = "cell values"  # stored separately (in the checkpoint)
        return d


def _check_fits_in_memory(config: MDConfig) -> None:
    """Refuse, before allocating anything, a box whose state (plus the potential array it
    is built from) exceeds this machine's physical memory: it would end in the kernel's
    out-of-memory kill, not in an error."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # no such query here: nothing to check
        return
    cells = math.prod(config.grid.shape)
    need = config.state_bytes() + 8 * cells
    if need > total:
        raise GrainflowInputError(
            f"an MD box of {cells:.3g} cells (lengths {list(config.lengths)}, cell_size {config.cell_size}) and "
            f"{config.n_particles} particles needs {need / 1e9:.1f} GB of memory, more than this machine's "
            f"{total / 1e9:.1f} GB: use a smaller box or larger cells")


def dataset_config(ds) -> dict:
    """The MDConfig dictionary a measured Dataset (`Simulation.fields`, `ensemble_fields`)
    was made with: its "config" JSON attribute, or, in files written before that existed,
    the flat config_* attributes (lists as JSON text or as arrays)."""
    text = ds.attrs.get("config")
    if isinstance(text, str):
        return json.loads(text)
    out = {}
    for key, value in ds.attrs.items():
        if key.startswith("config_"):
            if isinstance(value, str) and value[:1] == "[":
                value = json.loads(value)
            elif isinstance(value, np.ndarray):
                value = value.tolist()
            out[key[len("config_"):]] = value
    return out
