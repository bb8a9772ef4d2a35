"""A sound set without a whole engine: what the envs and pair collection then hear."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from difvar.audio import SoundBank
from difvar.audio.manifest import read_manifest
from difvar.audio.subset import make_subset


def test_subset_leaves_out_an_engine_and_keeps_the_rest(wordset: Path) -> None:
    whole = read_manifest(wordset / "manifest.csv")
    folder = make_subset("wordset", ["flite"], name="ws-no-flite")
    kept = read_manifest(folder / "manifest.csv")
    assert {c.engine for c in kept} == {c.engine for c in whole} - {"flite"}
    assert [c.path for c in kept] == [c.path for c in whole if c.engine != "flite"]
    # the envs read it like any built set: same clips, same MFCC, no flite speaker
    for split in ("train", "unseen"):
        src, sub = SoundBank(wordset, split), SoundBank(folder, split)
        assert not any(s.startswith("flite") for s in sub.speakers)
        rows = [src.paths.index(p) for p in sub.paths]
        np.testing.assert_array_equal(sub.features, src.features[rows])
    # the same arguments find it again; others under that name are refused, not overwritten
    assert make_subset("wordset", ["flite"], name="ws-no-flite") == folder
    with pytest.raises(ValueError, match="was not made as"):
        make_subset("wordset", ["festival"], name="ws-no-flite")


def test_subset_refuses_what_cannot_be_left_out(wordset: Path) -> None:
    with pytest.raises(ValueError, match="no clips of engine"):
        make_subset("wordset", ["rhvoice"], name="ws-bad")
    with pytest.raises(ValueError, match="leaves no train clip"):
        make_subset("wordset", ["espeak-ng", "flite", "festival"], name="ws-empty")
    assert not (wordset.parent / "ws-empty").exists()
