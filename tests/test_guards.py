"""Guards that the type checker asked for: states the code relied on without checking now fail clearly.

No compile: a results-file pair and the controller registry's dataclass only.
"""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest

from ailc_cli.controllers import controller_kind
from ailc_cli.storage.commit import FilePair


def _attr(name: str, value: int):
    def change(f: h5py.File) -> None:
        f.attrs[name] = value

    return change


def test_a_pair_committed_once_without_mirror_refuses_a_second_write(tmp_path):
    """``mirror=False`` keeps no working copy after its one commit: a later write names that, not ``None.f``."""
    target = tmp_path / "once.h5"
    pair = FilePair.create(target, mirror=False)
    pair.commit(_attr("a", 1))
    with pytest.raises(RuntimeError, match="no working copy"):
        pair.write(_attr("b", 2))
    pair.close()
    with h5py.File(target, "r") as f:  # the one commit is the file; the refused change is not in it
        assert int(f.attrs["a"]) == 1 and "b" not in f.attrs


def test_a_mirrored_pair_keeps_writing_after_commits(tmp_path):
    """The live-run pair (the default) still takes writes after every commit, each committed in turn."""
    target = tmp_path / "live.h5"
    pair = FilePair.create(target)
    for k in range(3):
        pair.commit(_attr(f"k{k}", k))
    pair.close()
    with h5py.File(target, "r") as f:
        assert [int(f.attrs[f"k{k}"]) for k in range(3)] == [0, 1, 2]


def test_a_closed_pair_has_no_latest_copy(tmp_path):
    pair = FilePair.create(tmp_path / "closed.h5")
    pair.commit(_attr("a", 1))
    pair.close()
    with pytest.raises(RuntimeError, match="no working copy"):
        pair.latest  # noqa: B018  (the property is what is tested)


def test_a_model_torque_kind_must_give_its_model():
    """The engine applies the model's inverse dynamics to a ``model_torque`` kind's u: without a model it cannot."""
    ct = controller_kind("computed_torque")
    assert ct.model_torque and ct.model_parameters is not None  # the shipped kind satisfies it
    with pytest.raises(ValueError, match="model_torque and model_parameters go together"):
        dataclasses.replace(ct, name="ct_without_model", model_parameters=None)
    with pytest.raises(ValueError, match="model_torque and model_parameters go together"):
        dataclasses.replace(controller_kind("pd"), name="pd_with_model", model_parameters=lambda cfg: np.zeros(8))
