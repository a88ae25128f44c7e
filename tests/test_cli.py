"""First-run frictions of ``sb3-trmrl``: one-line errors, the version, the yaml's number syntax, no silent CPU run."""

from __future__ import annotations

import pytest
import torch as th

import sb3_trmrl
from sb3_trmrl.arguments import env_steps
from sb3_trmrl.cli import _print_online_adaptation, main


def test_version(capsys):
    with pytest.raises(SystemExit, match="0"):
        main(["--version"])
    assert capsys.readouterr().out == f"sb3-trmrl {sb3_trmrl.__version__}\n"


def test_an_argparse_error_is_one_line(capsys):
    with pytest.raises(SystemExit, match="2"):
        main(["train", "TrMRL-PointGoal-v0", "--seed", "x"])
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "usage:" not in err
    assert err.startswith("sb3-trmrl train: error: argument --seed: invalid int value: 'x' (see sb3-trmrl train --help)")


def test_env_steps_take_the_yamls_floats():
    assert env_steps("1e4") == 10_000 and env_steps("2000000") == 2_000_000 and env_steps("2.5e5") == 250_000
    for bad in ("1.5", "0", "-3", "inf", "nan", "ten"):
        with pytest.raises(Exception, match=rf"not a whole number of env steps >= 1: '{bad}'"):
            env_steps(bad)


@pytest.mark.skipif(th.cuda.is_available(), reason="a machine with CUDA trains on it")
def test_cuda_without_cuda_is_refused_before_any_run(tmp_path, capsys):
    with pytest.raises(SystemExit, match="2"):
        main(["train", "TrMRL-PointGoal-v0", "--device", "cuda", "--log-folder", str(tmp_path)])
    assert "'cuda': CUDA is not available on this machine" in capsys.readouterr().err
    assert not any(tmp_path.iterdir()), "no run folder written"


def test_env_kwargs_take_dict_syntax_and_a_typo_is_named_cleanly(tmp_path):
    command = ["train", "TrMRL-PointGoal-v0", "--timesteps", "160", "--log-folder", str(tmp_path), "--no-progress"]
    with pytest.raises(SystemExit) as error:
        main([*command, "--params", "env_kwargs:dict(radus=2)", "n_envs:1", "n_steps:160", "batch_size:80"])
    message = str(error.value)
    assert message.startswith("sb3-trmrl: error: Unknown env kwarg(s) ['radus'] for PointGoalEnv; it takes")
    assert "was raised from the environment creator" not in message


def test_main_prints_the_adaptation_within_an_episode(capsys):
    rewards = [-1.0] * 5 + [-0.5] * 10 + [-0.1] * 5
    _print_online_adaptation(rewards * 6, 6, -14.63)
    out = capsys.readouterr().out
    assert "steps 1-5: -1.00, steps 16-20: -0.10; a memoryless policy's bound averages -0.73 per step" in out
