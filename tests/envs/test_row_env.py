"""Row-specific checks: ordinal blocks, the action lattice, the workspace edge, the voices."""

from pathlib import Path

import numpy as np
import pytest

from difvar.envs import default_voices, make_env
from difvar.envs.row import BLOCK_SIZE, BLOCK_SPACING, RowEnv


@pytest.fixture()
def env(make_world) -> RowEnv:
    return make_world("row")


def test_blocks_are_ordered_left_to_right_in_the_image(env: RowEnv) -> None:
    for seed in range(5):
        env.reset(seed=seed)
        pts = np.c_[env.block_positions(), np.full(4, BLOCK_SIZE / 2)]
        u = env.camera.project(pts, 64, 64)[:, 0]
        assert np.all(np.diff(u) > 0)
        # four blocks in a line, BLOCK_SPACING apart
        np.testing.assert_allclose(np.diff(np.sort(env.object_positions()[:, 1])), BLOCK_SPACING)


def test_unseen_domain_uses_unseen_speakers(wordset: Path) -> None:
    orig, uns = make_env("row"), make_env("row", domain="unseen")
    assert orig.bank.split == "train" and uns.bank.split == "unseen"
    assert not set(orig.bank.speakers) & set(uns.bank.speakers)
    orig.close()
    uns.close()


def test_gripper_stays_on_the_lattice_through_the_block_centres(env: RowEnv) -> None:
    """Every reachable cell is exactly above a block or >= 5.5 cm from every block."""
    rng = np.random.default_rng(0)
    for ep in range(3):
        env.reset(seed=ep)
        origin, step = env.block_positions()[0], env.action_step
        np.testing.assert_allclose(step, [0.055, 0.11])
        for _ in range(40):  # random moves, many of them against the workspace edge
            env.step(int(rng.integers(5)))
            cells = (env.gripper_xy - origin) / step
            np.testing.assert_allclose(cells, np.round(cells), atol=1e-6)
        # every block centre is a lattice point, so the gripper can be exactly above it
        d = np.linalg.norm(env.block_positions() - env.gripper_xy, axis=1)
        assert np.all((d < 1e-6) | (d > step.min() - 1e-6))


def test_a_move_out_of_the_workspace_is_a_no_op(env: RowEnv) -> None:
    env.reset(seed=0)
    for _ in range(20):  # -x until the edge
        env.step(2)
    edge = env.gripper_xy
    env.step(2)
    np.testing.assert_allclose(env.gripper_xy, edge)
    env.step(1)
    np.testing.assert_allclose(env.gripper_xy, edge + [env.action_step[0], 0.0])


def test_place_and_voices_are_separate_choices(wordset) -> None:
    """domain picks the place, voices the speakers; voices default to the domain's own."""
    assert default_voices("original") == "train" and default_voices("unseen") == "unseen"
    banks = {}
    for domain, voices in [("original", None), ("original", "unseen"), ("unseen", "train")]:
        env = make_env("row", domain=domain, voices=voices)
        banks[(domain, voices)] = env.bank
        assert env.voices == (voices or default_voices(domain))
        env.close()
    train = make_env("row", domain="original").bank
    unseen = make_env("row", domain="unseen").bank
    assert banks[("original", None)] is train
    assert banks[("original", "unseen")] is unseen  # Table 1: original place, unseen voices
    assert banks[("unseen", "train")] is train
    assert train.split == "train" and unseen.split == "unseen"
    assert not set(train.speakers) & set(unseen.speakers)
    with pytest.raises(ValueError, match="voices"):
        make_env("row", voices="nobody")
