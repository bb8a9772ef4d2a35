"""The command line's options are the configs' fields: choices, defaults, one-line refusals.

Every option that names something (a world, a method, a sound set, a reward kind, a place)
lists its choices in ``--help``, a value outside them is refused by the parser in one line with
exit status 2, and every default shown is the config field's. These run the real CLI and stop
at parsing (well under a second each).
"""

from __future__ import annotations

import re
from typing import Any, get_args

import pytest
from typer.testing import CliRunner

from difvar.audio.corpora import CORPORA
from difvar.cli import app
from difvar.config import (
    REWARD_KINDS,
    CollectConfig,
    DemoBudget,
    Domain,
    EnvName,
    EvalConfig,
    FinetuneConfig,
    MethodName,
    PPOConfig,
    RewardKind,
    RLConfig,
    Voices,
)
from difvar.config_methods import Table1Config
from difvar.envs import ENVS
from difvar.methods import METHODS
from difvar.options import OPTION_OF_FIELD

runner = CliRunner(env={"COLUMNS": "250"})  # one help row per option


def _help_row(cmd: list[str], option: str) -> str:
    """The help of ``option`` (its rows, up to the next option's), one line."""
    res = runner.invoke(app, [*cmd, "--help"])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    start = next(i for i, row in enumerate(lines) if re.search(rf"{option}(\s|$)", row))
    rows = [lines[start]]
    for row in lines[start + 1 :]:
        if re.match(r"^[│|]\s*(\*\s*)?(--|[A-Z]+\s)", row) or not row.startswith("│"):
            break
        rows.append(row)
    return " ".join(" ".join(r.strip("│ ").split()) for r in rows)


def test_the_configs_name_what_the_registries_hold() -> None:
    assert set(get_args(EnvName)) == set(ENVS)
    assert set(get_args(MethodName)) == set(METHODS)
    assert set(get_args(RewardKind)) == set(REWARD_KINDS)
    assert all(spec.doc for spec in REWARD_KINDS.values())
    assert [k for k, v in REWARD_KINDS.items() if v.current_sound] == ["ic", "ic+"]
    assert [k for k, v in REWARD_KINDS.items() if v.rectified] == ["i+", "ic+"]


@pytest.mark.parametrize(
    ("cmd", "option", "choices"),
    [
        (["collect"], "--env", get_args(EnvName)),
        (["collect"], "--sounds", ", ".join(CORPORA)),
        (["collect"], "--domain", get_args(Domain)),
        (["train-rl"], "--method", get_args(MethodName)),
        (["train-rl"], "--reward", get_args(RewardKind)),
        (["train-rl"], "--env", get_args(EnvName)),
        (["evaluate"], "--domain", get_args(Domain)),
        (["evaluate"], "--voices", get_args(Voices)),
        (["evaluate"], "--method", get_args(MethodName)),
        (["finetune"], "--reward", get_args(RewardKind)),
        (["finetune"], "--domain", get_args(Domain)),
        (["collect-user-pairs"], "--env", get_args(EnvName)),
        (["render"], "--env", get_args(EnvName)),
        (["sounds", "build"], "SET", ", ".join(CORPORA)),
        (["experiment", "finetune"], "--ft-reward", get_args(RewardKind)),
        (["experiment", "table3"], "--ft-reward", get_args(RewardKind)),
    ],
)
def test_help_lists_the_choices(cmd: list[str], option: str, choices: Any) -> None:
    listed = choices if isinstance(choices, str) else "|".join(choices)
    assert listed in _help_row(cmd, option)


@pytest.mark.parametrize(
    "args",
    [
        ["collect", "--out", "x.h5", "--env", "nosuch"],
        ["train-rl", "--out", "r", "--env", "nosuch"],
        ["collect-user-pairs", "--env", "nosuch", "--out", "u", "--labels", "3"],
        ["render", "--out", "x.gif", "--env", "nosuch"],
    ],
)
def test_a_bad_env_is_refused_by_the_parser(args: list[str], tmp_path: Any, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, args)
    out = res.output.strip()
    assert res.exit_code == 2, out
    assert len(out.splitlines()) == 1 and "Traceback" not in out, out
    assert "--env" in out and "nosuch" in out
    assert all(f"'{name}'" in out for name in get_args(EnvName)), out
    assert not any(tmp_path.iterdir())


def test_other_parse_errors_are_one_line_too() -> None:
    for args in (["train-rl"], ["train-rl", "--out", "r", "--nosuch"], ["sounds", "build", "x"]):
        res = runner.invoke(app, args)
        assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
    assert "Usage" in runner.invoke(app, []).output  # no command: the help


def test_an_entropy_annealing_without_its_span_is_refused(tmp_path: Any) -> None:
    out = tmp_path / "r"
    args = ["train-rl", "--out", str(out), "--method", "oracle", "--ent-coef-final", "0"]
    res = runner.invoke(app, args)
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
    assert "--ent-anneal-end" in res.output and not out.exists()


def test_a_start_curriculum_needs_a_world_with_a_solver_path(tmp_path: Any) -> None:
    out = tmp_path / "r"
    args = ["train-rl", "--out", str(out), "--method", "oracle", "--env", "row"]
    for extra in (["--start-curriculum", "0.5"], ["--start-curriculum", "1.5"]):
        res = runner.invoke(app, [*args, *extra])
        assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
        assert "--start-curriculum" in res.output and not out.exists()


def test_a_discount_out_of_range_is_refused(tmp_path: Any) -> None:
    out = tmp_path / "r"
    res = runner.invoke(
        app, ["train-rl", "--out", str(out), "--method", "oracle", "--gamma", "1.5"]
    )
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
    assert "--gamma" in res.output and not out.exists()


@pytest.mark.parametrize("flag", ["--mask-failed-actions", "--mask-tried-actions"])
def test_masked_sampling_is_refused(tmp_path: Any, flag: str) -> None:
    res = runner.invoke(app, ["evaluate", "--run", str(tmp_path), "--stochastic", flag])
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
    assert flag in res.output and not any(tmp_path.iterdir())


def test_a_revisit_tolerance_out_of_range_is_one_line(tmp_path: Any) -> None:
    res = runner.invoke(
        app,
        ["evaluate", "--run", str(tmp_path), "--mask-tried-actions", "--revisit-tolerance", "2"],
    )
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
    assert "--revisit-tolerance" in res.output and not any(tmp_path.iterdir())


def _default(cmd: list[str], option: str) -> str:
    found = re.search(r"\[default: ([^\]]+)\]", _help_row(cmd, option))
    assert found, (cmd, option)
    return found.group(1)


DEFAULTS = [  # command, config, fields whose defaults its help shows
    (["collect"], CollectConfig, ["n", "domain", "image_size"]),
    (["train-rl"], RLConfig, ["steps", "reward", "n_envs", "method"]),
    (["evaluate"], EvalConfig, ["episodes_per_intent", "seeds", "domain", "voices"]),
    (["finetune"], FinetuneConfig, ["old_pairs", "rl_steps", "rl_learning_rate", "rl_target_kl"]),
    (["train-rl"], PPOConfig, ["gamma", "gae_lambda"]),
    (["demo"], DemoBudget, ["pairs", "rep_epochs", "rl_steps", "n_envs"]),
    (["experiment", "finetune"], FinetuneConfig, ["old_pairs", "rl_steps"]),
    (["experiment", "table3"], FinetuneConfig, ["old_pairs", "rl_steps"]),
    (["experiment", "labels"], EvalConfig, ["episodes_per_intent"]),
    (["experiment", "table1"], Table1Config, ["steps", "pairs", "n_envs", "episodes_per_intent"]),
]


@pytest.mark.parametrize(
    ("cmd", "config", "field"),
    [(cmd, config, field) for cmd, config, fields in DEFAULTS for field in fields],
)
def test_defaults_in_help_are_the_configs(cmd: list[str], config: Any, field: str) -> None:
    option = OPTION_OF_FIELD.get(field, "--" + field.replace("_", "-"))
    assert _default(cmd, option) == str(getattr(config(), field))


def test_table1_methods_default_to_the_configs() -> None:
    assert _default(["experiment", "table1"], "--methods") == ",".join(Table1Config().methods)
