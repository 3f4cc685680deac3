"""Checkpoints of a simulation: one JSON header line (configuration, seed, events, the SHA-256
of the state) and the engine's exact state. Written atomically; read back with every
check a damaged or edited file can fail (its magic, format, dimension, header against
state, checksum), each with its own `CheckpointError`.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__, _core
from ..errors import (
    CheckpointDimensionError,
    CheckpointVersionError,
    CorruptCheckpointError,
    ForeignCheckpointError,
    GrainflowInputError,
    TruncatedCheckpointError,
    engine_error,
)
from ..io import atomic_write_bytes
from .config import MDConfig


def _check_header_against_engine(config: "MDConfig", engine, where: str, path: str) -> None:
    """The header's configuration must describe the state it came with: particle count,
    box, cell size and the model's parameters (an edited header is refused, not believed)."""
    setup = engine.setup()
    pairs: list[tuple[str, Any, Any]] = [("n_particles", config.n_particles, engine.n),
                                         ("dimension", config.dim, engine.dim)]
    pairs += [(f"lengths[{k}]", a, b) for k, (a, b) in enumerate(zip(config.lengths, setup["lengths"], strict=False))]
    pairs += [(key, getattr(config, key), setup[key]) for key in ("cell_size", "alpha", "delta", "mass", "diameter",
                                                                   "block")]
    for name, in_header, in_state in pairs:
        if in_header != in_state and not (isinstance(in_header, float) and math.isclose(in_header, in_state,
                                                                                        rel_tol=1e-12)):
            raise CorruptCheckpointError(f"{where}: its header says {name} = {in_header}, its state "
                                         f"{in_state} (an edited or mismatched header)", path)




#: the first key of every checkpoint's header
CHECKPOINT_MAGIC = "grainflow-md-checkpoint"


@dataclass(frozen=True)
class SavedState:
    """A checkpoint read back and checked: the configuration, the seed, the engine restored
    from the state, and the header (events, initial energy, the run's plan)."""

    config: MDConfig
    seed: int
    engine: Any
    header: dict


def write_checkpoint(path, body: bytes, *, dim: int, seed: int, config: dict, events: int, initial_energy: float,
                     plan: dict | None) -> Path:
    """Write the header line and the engine state `body` atomically (temp file + rename)."""
    header = {"magic": CHECKPOINT_MAGIC, "grainflow_version": __version__,
              "format": int(_core.CHECKPOINT_FORMAT), "dim": dim, "seed": seed, "config": config,
              "events": events, "initial_energy": initial_energy,
              "body_bytes": len(body), "body_sha256": hashlib.sha256(body).hexdigest(),
              "plan": plan}
    return atomic_write_bytes(path, json.dumps(header).encode() + b"\n" + body)


def read_checkpoint(path) -> SavedState:
    """Read a checkpoint and check it: the file, the header's magic and format, the engine's
    own decoding, the header's configuration against the state, the checksum, the seed."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise GrainflowInputError(f"checkpoint {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise GrainflowInputError(f"checkpoint {str(path)!r} is a directory") from None
    head, _, body = raw.partition(b"\n")
    try:
        header = json.loads(head)
    except ValueError:
        raise ForeignCheckpointError(f"{str(path)!r} is not a grainflow MD checkpoint", str(path)) from None
    if not isinstance(header, dict) or header.get("magic") != CHECKPOINT_MAGIC:
        raise ForeignCheckpointError(f"{str(path)!r} is not a grainflow MD checkpoint", str(path))
    if header.get("format") not in list(_core.READABLE_CHECKPOINT_FORMATS):
        raise CheckpointVersionError(
            f"checkpoint {str(path)!r} has format {header.get('format')} (grainflow "
            f"{header.get('grainflow_version')}); this build reads formats "
            f"{', '.join(map(str, _core.READABLE_CHECKPOINT_FORMATS))}", str(path))
    where = f"checkpoint {str(path)!r}"
    try:
        engine = _core.MdEngine.from_bytes(body)
    except _core.EngineError as exc:
        raise engine_error(exc, path=str(path)) from None
    try:
        cfg = dict(header["config"])
    except (KeyError, TypeError, ValueError):
        raise CorruptCheckpointError(f"{where}: its header has no configuration", str(path)) from None
    if cfg.get("potential") == "cell values":
        # the exact cell values live in the engine state: read them back
        cfg["potential"] = np.asarray(engine.cell_values())
    config = MDConfig.from_mapping(cfg)
    if config.dim != engine.dim:
        raise CheckpointDimensionError(f"checkpoint {str(path)!r}: its header describes a {config.dim}D box, "
                                     f"its state a {engine.dim}D one", str(path))
    _check_header_against_engine(config, engine, where, str(path))
    # last, the checksum: a damaged state that still decodes is caught here (the
    # engine's own checks above name the more specific faults first)
    if "body_sha256" in header:  # written since the checksum was introduced: verify it
        if len(body) != header.get("body_bytes"):
            raise TruncatedCheckpointError(f"{where}: {len(body)} bytes of state, its header says "
                                           f"{header.get('body_bytes')} (a truncated or extended copy)", str(path))
        if hashlib.sha256(body).hexdigest() != header["body_sha256"]:
            raise CorruptCheckpointError(f"{where}: the state does not match its SHA-256 checksum (the file "
                                         "was damaged or edited after it was written)", str(path))
    seed = header.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise CorruptCheckpointError(f"{where}: its header has no valid seed ({seed!r})", str(path))
    return SavedState(config, seed, engine, header)
