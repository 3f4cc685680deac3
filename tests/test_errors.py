"""One error hierarchy: the engine's typed errors reach Python as distinct grainflow
exceptions, so that a caller can tell bad input from a damaged file."""

import json

import numpy as np
import pytest

from grainflow import GrainflowError, GrainflowInputError, _core
from grainflow.errors import (
    CheckpointError,
    CheckpointVersionError,
    CorruptCheckpointError,
    EngineParameterError,
    ForeignCheckpointError,
    TooDenseError,
    TruncatedCheckpointError,
    engine_error,
)
from grainflow.hydro import SolverError
from grainflow.md import MDConfig, Simulation


@pytest.fixture
def checkpoint(tmp_path):
    sim = Simulation(MDConfig(n_particles=20, lengths=(20.0, 10.0), w0=1.0, block=10.0), seed=3)
    sim.run(20, progress=False)
    path = sim.save(tmp_path / "run.ckpt")
    head, _, body = path.read_bytes().partition(b"\n")
    return path, head, body


def _write(path, head, body):
    path.write_bytes(head + b"\n" + body)
    return path


def test_every_engine_error_is_a_grainflow_error():
    for cls in (EngineParameterError, TooDenseError, TruncatedCheckpointError, ForeignCheckpointError,
                CheckpointVersionError, CorruptCheckpointError, SolverError):
        assert issubclass(cls, GrainflowError)
    assert issubclass(CheckpointError, GrainflowInputError) and issubclass(GrainflowInputError, ValueError)


def test_a_bad_engine_parameter_is_named():
    values = np.zeros((20, 10))
    with pytest.raises(_core.EngineError) as info:
        _core.MdEngine(values, [20.0, 10.0], 1.0, 1.5, 0.1, 10, 1.0, 1)
    err = engine_error(info.value)
    assert isinstance(err, EngineParameterError) and err.parameter == "alpha" and "alpha" in str(err)


def test_truncated_foreign_old_and_corrupt_checkpoints_are_told_apart(checkpoint, tmp_path):
    path, head, body = checkpoint
    assert Simulation.load(path).events > 0
    with pytest.raises(TruncatedCheckpointError, match="truncated") as info:
        Simulation.load(_write(tmp_path / "cut.ckpt", head, body[: len(body) // 2]))
    assert info.value.path.endswith("cut.ckpt") and "cut.ckpt" in str(info.value)
    with pytest.raises(ForeignCheckpointError):
        Simulation.load(_write(tmp_path / "foreign.ckpt", head, b"XXXXXXXX" + body[8:]))
    (tmp_path / "text.ckpt").write_text("hello\nworld")
    with pytest.raises(ForeignCheckpointError):
        Simulation.load(tmp_path / "text.ckpt")
    newer = body[:8] + (int(_core.CHECKPOINT_FORMAT) + 1).to_bytes(8, "little") + body[16:]
    with pytest.raises(CheckpointVersionError, match="format"):
        Simulation.load(_write(tmp_path / "newer.ckpt", head, newer))
    header = json.loads(head)
    header["format"] = 0
    with pytest.raises(CheckpointVersionError):
        Simulation.load(_write(tmp_path / "old.ckpt", json.dumps(header).encode(), body))
    with pytest.raises(CorruptCheckpointError, match="damaged"):
        Simulation.load(_write(tmp_path / "long.ckpt", head, body + b"\0" * 8))


def test_every_engine_error_reaches_python_as_one_type_with_its_kind():
    # issue 34: one EngineError in Rust, mapped once: a grid error is the kind "grid" and a
    # GrainflowInputError whose str() is the message; a bad obstacle rule names its parameter
    from grainflow import _core
    from grainflow.errors import EngineParameterError, GrainflowInputError, engine_error

    with pytest.raises(_core.EngineError) as grid:
        _core.cell_grid_shape([10.0, 10.5], 1.0)  # not a whole number of cells
    assert isinstance(grid.value, ValueError) and grid.value.args[0] == "grid"
    assert str(grid.value) == grid.value.args[1] and "10.5" in str(grid.value)
    mapped = engine_error(grid.value)
    assert type(mapped) is GrainflowInputError and str(mapped) == grid.value.args[1]
    with pytest.raises(_core.EngineError) as rule:
        _core.MdEngine(np.zeros((8, 8, 8)), [8.0, 8.0, 8.0], 1.0, 0.85, 0.1643, 10, 1.0, 1, 1.0, 1.0, 10.0,
                       obstacle_centre=[4.0, 4.0, 4.0], obstacle_radius=1.0, obstacle_rule="sticky")
    bad = engine_error(rule.value)
    assert isinstance(bad, EngineParameterError) and bad.parameter == "obstacle_rule" and "sticky" in str(bad)
