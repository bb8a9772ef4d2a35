"""The adaptive start curriculum: its rule, its checks, and a real training that moves it."""

from __future__ import annotations

from pathlib import Path

import pytest
from checks import last_scalars
from rl_budgets import tiny_rl

from difvar.config import StartCurriculumConfig
from difvar.methods import get_method
from difvar.rl.curriculum import CURRICULUM_FILE, StartCurriculum, next_reach
from difvar.utils import read_json, write_json


def test_a_reach_grows_on_success_shrinks_on_failure_and_keeps_its_bounds() -> None:
    cfg = StartCurriculumConfig(share=0.5, first_reach=4, max_reach=20, growth=1.5)
    assert next_reach(4, 0.5, cfg) == 6  # raise_at 0.5: ceil(4 * 1.5)
    assert next_reach(6, 0.3, cfg) == 6  # between the two thresholds: kept
    assert next_reach(9, 0.05, cfg) == 6  # below lower_at 0.1: floor(9 / 1.5)
    assert next_reach(5, 0.0, cfg) == 4 and next_reach(4, 0.0, cfg) == 4  # never below first
    assert next_reach(18, 1.0, cfg) == 20 and next_reach(20, 1.0, cfg) == 20  # nor above max
    small = StartCurriculumConfig(first_reach=1, growth=1.1)
    assert next_reach(1, 1.0, small) == 2 and next_reach(3, 0.0, small) == 2  # a step at least


def test_the_curriculum_config_refuses_what_cannot_work() -> None:
    with pytest.raises(ValueError, match="lower_at"):
        StartCurriculumConfig(raise_at=0.2, lower_at=0.3)
    with pytest.raises(ValueError, match="max_reach"):
        StartCurriculumConfig(first_reach=8, max_reach=4)
    with pytest.raises(ValueError, match="start_curriculum"):
        tiny_rl(env="row", start_curriculum=StartCurriculumConfig(share=0.5))


def test_training_moves_each_goals_reach_by_its_own_episodes(tmp_path: Path) -> None:
    """A real PPO on Desk (the Oracle: no representation to train), every episode started by
    the curriculum in its frontier band, resumed from saved
    reaches of 6 that an untrained policy cannot keep: each goal's reach shrinks by the rule,
    and the changes are logged and saved."""
    curriculum = StartCurriculumConfig(
        share=1.0,
        frontier=1.0,
        first_reach=1,
        max_reach=6,
        growth=2.0,
        raise_at=0.9,
        lower_at=0.6,
        window=2,
    )
    write_json(tmp_path / CURRICULUM_FILE, {"reaches": [6, 6, 6, 6], "history": []})
    cfg = tiny_rl(
        steps=256,
        env="desk",
        method="oracle",
        start_curriculum=curriculum,
        env_kwargs={"episode_length": 8},
    )
    get_method("oracle").train(cfg, tmp_path, progress=False)
    saved = read_json(tmp_path / CURRICULUM_FILE)
    assert saved["config"] == curriculum.model_dump()
    last = {g: 6 for g in range(4)}
    for change in saved["history"]:  # every change follows the rule from the one before
        g = change["goal"]
        assert change["rate"] < curriculum.lower_at or change["rate"] >= curriculum.raise_at
        assert change["reach"] == next_reach(last[g], change["rate"], curriculum), change
        last[g] = change["reach"]
    assert list(last.values()) == saved["reaches"]
    assert sum(r < 6 for r in saved["reaches"]) >= 3, saved  # 8 frontier episodes per goal
    logged = last_scalars(tmp_path, "curriculum/reach_")
    assert [logged[f"curriculum/reach_{g}"] for g in range(4)] == saved["reaches"]
    assert last_scalars(tmp_path, "curriculum/success_")


def test_a_continued_run_starts_from_the_reaches_of_the_run_it_continues(tmp_path: Path) -> None:
    cfg = StartCurriculumConfig(share=0.5, first_reach=4, max_reach=50)
    trained, tuned = tmp_path / "trained", tmp_path / "tuned"
    write_json(trained / CURRICULUM_FILE, {"reaches": [9, 4, 72, 6], "history": []})
    assert StartCurriculum(cfg, 4, tuned, continued_from=trained).reaches == [9, 4, 50, 6]
    assert StartCurriculum(cfg, 4, tuned).reaches == [4, 4, 4, 4]  # a new run: the first reach
    write_json(tuned / CURRICULUM_FILE, {"reaches": [5, 5, 5, 5], "history": []})
    assert StartCurriculum(cfg, 4, tuned, continued_from=trained).reaches == [5] * 4  # its own
    assert StartCurriculum(cfg, 3, tmp_path / "other", continued_from=trained).reaches == [4] * 3


def test_the_frontier_band_starts_at_reach_over_growth() -> None:
    cfg = StartCurriculumConfig(share=0.5, frontier=0.5, first_reach=1, growth=1.5)
    c = StartCurriculum(cfg, 4, Path("/nonexistent-run"))
    c.reaches = [1, 4, 9, 100]
    assert c.lows() == [1, 3, 6, 67]
