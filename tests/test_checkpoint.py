"""The checkpoint format: round trip, atomic write, and clear refusals."""

from pathlib import Path

import pytest
import torch

from uavnav.checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from uavnav.contract import particle_spec
from uavnav.errors import UserError


def test_round_trip(tmp_path: Path) -> None:
    actor = torch.nn.Linear(10, 2)
    ckpt = Checkpoint(
        algorithm="maddpg",
        spec=particle_spec(3),
        config={"world": "particle"},
        actors=[actor.state_dict()],
        actor_hidden=(64, 64),
        info={"episodes": 3},
    )
    path = tmp_path / "m.pt"
    save_checkpoint(path, ckpt)
    loaded = load_checkpoint(path)
    assert loaded.spec == ckpt.spec
    assert loaded.actor_hidden == (64, 64)
    torch.testing.assert_close(loaded.actors[0]["weight"], actor.weight.detach())
    assert [p.name for p in tmp_path.iterdir()] == ["m.pt"]  # no temporary file left behind


def test_missing_and_foreign_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "absent.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(UserError, match="not a uavnav checkpoint"):
        load_checkpoint(junk)
