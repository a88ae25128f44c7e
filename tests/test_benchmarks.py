"""The benchmarks/ scripts: learning.py's bookkeeping, the report tools (compare, merge) and the run readers."""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import numpy as np
import pytest
import yaml

from sb3_trmrl.meta_tests import MetaTestSpec

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str) -> ModuleType:
    """
    A ``benchmarks/`` or ``benchmarks/analysis/`` script imported as a module (they are not a package; as when run,
    they import each other).
    """
    if str(ROOT / "benchmarks") not in sys.path:
        sys.path.insert(0, str(ROOT / "benchmarks"))
    path = ROOT / "benchmarks" / f"{name}.py"
    if not path.exists():
        path = ROOT / "benchmarks" / "analysis" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def learning() -> ModuleType:
    return _script("learning")


def _run_folder(folder: Path, model_steps: int | None, config_budget: int) -> Path:
    """A run folder as ``train`` leaves it: ``config.yml`` (the budget), ``model.zip`` (SB3's ``data`` entry)."""
    folder.mkdir(parents=True)
    (folder / "config.yml").write_text(yaml.safe_dump({"n_timesteps": config_budget}))
    if model_steps is not None:
        with zipfile.ZipFile(folder / "model.zip", "w") as archive:
            archive.writestr("data", json.dumps({"num_timesteps": model_steps}))
    return folder


def test_finished_reads_the_model_steps(learning: ModuleType, tmp_path: Path) -> None:
    assert learning._finished(_run_folder(tmp_path / "done", 2_000_896, 2_000_000), 2_000_000)
    assert not learning._finished(_run_folder(tmp_path / "interrupted", None, 2_000_000), 2_000_000)
    assert not learning._finished(tmp_path / "absent", 2_000_000)
    # a 2 M run being extended to 5 M: config.yml already says 5 M, model.zip is still the 2 M model
    extending = _run_folder(tmp_path / "extending", 2_000_000, 5_000_000)
    assert not learning._finished(extending, 5_000_000)  # resumed, not reported as a 5 M result
    assert not learning._finished(extending, 2_000_000)  # its model is not a run for 2 M steps
    assert not learning._finished(_run_folder(tmp_path / "larger", 5_000_000, 5_000_000), 2_000_000)


def test_each_variant_of_a_command_has_its_own_run_folder(learning: ModuleType, tmp_path: Path) -> None:
    """The folder's digest names the budget, --env-kwargs and --params: variants never share a folder."""
    args = argparse.Namespace(env_id="TrMRL-PointGoal-v0", budget=800, runs_folder=tmp_path)
    plain = learning._folder(args, "trmrl", 0, {}, {})
    assert plain.parent == tmp_path / "trmrl" and plain.name.startswith("TrMRL-PointGoal-v0_0_")
    others = [
        learning._folder(args, "trmrl", 0, {"n_transitions": 20}, {}),
        learning._folder(args, "trmrl", 0, {}, {"gamma": 0.9}),
        learning._folder(args, "trmrl", 1, {}, {}),
        learning._folder(
            argparse.Namespace(env_id="TrMRL-PointGoal-v0", budget=1600, runs_folder=tmp_path), "trmrl", 0, {}, {}
        ),
    ]
    assert len({plain, *others}) == 5


def _config(folder: Path, hyperparams: dict[str, object]) -> Path:
    """A run folder's ``config.yml`` as ``train`` writes it."""
    folder.mkdir(parents=True)
    saved = {"env_id": "TrMRL-PointGoal-v0", "method": "trmrl", "algo": "ppo", "hyperparams": hyperparams, "seed": 0}
    (folder / "config.yml").write_text(yaml.safe_dump(saved))
    return folder


def _model_zip(path: Path, steps: int) -> Path:
    """An SB3 model zip as far as the benchmarks read it: its ``data`` entry's step count."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps({"num_timesteps": steps}))
    return path


def _meta_eval_log(
    folder: Path,
    records: list[tuple[int, float, str]] | list[tuple[int, float, str, float]],
    best_steps: int | None = None,
    n_tasks: tuple[int, ...] = (),
) -> Path:
    """
    A run's ``meta_eval.jsonl`` as ``MetaEvalCallback`` writes it (steps, score, split and optionally the mean return,
    else 0; 50 tasks x 1 episode unless ``n_tasks`` gives each record's), and its ``best/`` model at ``best_steps``
    (default: the callback's pick, the first of the highest score, then return).
    """
    folder.mkdir(parents=True, exist_ok=True)
    tasks = n_tasks or (50,) * len(records)
    full = [(*record, 0.0)[:4] for record in records]
    lines = [
        json.dumps(
            {"timesteps": steps, "score": score, "split": split, "n_tasks": n, "n_episodes": 1, "seed": 0}
            | {"returns_per_episode": [mean_return]}
        )
        for (steps, score, split, mean_return), n in zip(full, tasks, strict=True)
    ]
    (folder / "meta_eval.jsonl").write_text("\n".join(lines) + "\n")
    first_best = int(max(full, key=lambda record: (record[1], record[3]))[0])
    _model_zip(folder / "best" / "best_model.zip", first_best if best_steps is None else best_steps)
    return folder


def test_selection_reads_the_first_best_validation(learning: ModuleType, tmp_path: Path) -> None:
    curve = [(100, 0.5, "train"), (200, 0.96, "train"), (300, 0.96, "train"), (400, 0.9, "train")]
    selection = learning._selection(_meta_eval_log(tmp_path / "val", curve))
    assert selection is not None
    assert (selection["steps"], selection["score"]) == (200, 0.96)  # the callback keeps the first of a tie
    assert (selection["n_tasks"], selection["n_episodes"], selection["seed"], selection["every"]) == (50, 1, 0, 100)
    assert selection["curve"] == [[100, 0.5], [200, 0.96], [300, 0.96], [400, 0.9]]
    # stopped after the 300-step evaluation, resumed from the 100-step checkpoint: 200 and 300 evaluated again
    again = [(100, 0.5, "train"), (200, 0.6, "train"), (300, 0.7, "train"), (200, 0.8, "train"), (300, 0.65, "train")]
    resumed_curve = learning._selection(_meta_eval_log(tmp_path / "again", again))
    assert resumed_curve is not None and resumed_curve["steps"] == 200 and resumed_curve["every"] == 100
    assert resumed_curve["curve"] == [[100, 0.5], [200, 0.8], [300, 0.65]]
    # equal success: the callback keeps the higher mean return (MetaEvalCallback's meta_eval_rank)
    returns = [(100, 0.5, "train", 4000.0), (200, 0.96, "train", 4635.0), (300, 0.96, "train", 4688.0)]
    tied = learning._selection(_meta_eval_log(tmp_path / "tied", returns))
    assert tied is not None and (tied["steps"], tied["score"], tied["rule"]) == (300, 0.96, learning.RANK_RULE)
    assert selection["rule"] == learning.RANK_RULE
    # a run trained before ties went by the return kept the first of the tie: read as such, not refused
    former = learning._selection(_meta_eval_log(tmp_path / "former", returns, best_steps=200))
    assert former is not None and (former["steps"], former["rule"]) == (200, learning.FORMER_RANK_RULE)
    # one evaluation on the held-out tasks makes best/ a pick on the meta-test tasks: no validated row
    assert learning._selection(_meta_eval_log(tmp_path / "mixed", [(100, 0.5, "train"), (200, 0.9, "test")])) is None
    assert learning._selection(tmp_path / "none") is None
    lost = _meta_eval_log(tmp_path / "lost", curve)
    (lost / "best" / "best_model.zip").unlink()
    with pytest.raises(SystemExit, match=r"validated on the train split but has no best/best_model.zip"):
        learning._selection(lost)
    # stopped after logging the 300-step evaluation, before saving its model: best/ is still the 100-step pick
    stopped = _meta_eval_log(tmp_path / "stopped", [(100, 0.5, "train"), (300, 0.9, "train")], best_steps=100)
    with pytest.raises(SystemExit, match=r"model of 100 steps, but the best validation .* is at 300 steps"):
        learning._selection(stopped)
    resumed = _meta_eval_log(tmp_path / "resumed", curve[:2], n_tasks=(50, 20))  # resumed with other settings
    with pytest.raises(SystemExit, match=r"mixes validation rules .*\(20, 1, 0\), \(50, 1, 0\)"):
        learning._selection(resumed)


def test_validation_rule_is_checked(learning: ModuleType, tmp_path: Path) -> None:
    validated = _meta_eval_log(tmp_path / "val", [(100, 0.5, "train")])
    monitored = _meta_eval_log(tmp_path / "test", [(100, 0.5, "test")])
    learning._check_validation(validated, 50, 1)
    learning._check_validation(monitored, 0, 1)
    learning._check_validation(tmp_path / "not_started", 50, 1)  # nothing evaluated yet: any rule may start it
    with pytest.raises(SystemExit, match=r"test was meta-evaluated on the test split .* on 50 training-distribution"):
        learning._check_validation(monitored, 50, 1)
    with pytest.raises(SystemExit, match=r"val was validated on 50 training-distribution tasks x 1 episodes: give --valid"):
        learning._check_validation(validated, 0, 1)
    with pytest.raises(SystemExit, match=r"validated on 50 tasks x 1 episodes, not --validation-tasks 20"):
        learning._check_validation(validated, 20, 1)
    assert learning._validation_kwargs(0, None) == {}
    assert learning._validation_kwargs(50, None) == {
        "meta_eval_split": "train",
        "meta_eval_tasks": 50,
        "meta_eval_episodes": 1,
    }
    assert learning._validation_kwargs(50, 3)["meta_eval_episodes"] == 3
    for tasks, episodes, error in ((50, 0, "need tasks >= 0 and episodes >= 1"), (-1, None, "--validation-tasks -1")):
        with pytest.raises(SystemExit, match=error):
            learning._validation_kwargs(tasks, episodes)
    with pytest.raises(SystemExit, match=r"--validation-episodes 2 needs --validation-tasks"):
        learning._validation_kwargs(0, 2)


def test_best_model_is_evaluated_with_its_own_stats(
    learning: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``model=BEST_MODEL`` meta-tests ``best/best_model.zip`` with the stats saved beside it, in its own cache entry."""
    folder = _config(tmp_path / "run", {"normalize": "dict(norm_obs_keys=['transitions'])"})
    _model_zip(folder / "model.zip", 2000)
    _model_zip(folder / "best" / "best_model.zip", 1900)
    (folder / "vecnormalize.pkl").write_text("final")
    (folder / "best" / "best_model_vecnormalize.pkl").write_text("best")
    seen: list[tuple[str, str]] = []

    def evaluate_meta(model: str, spec: MetaTestSpec, **kwargs: object) -> SimpleNamespace:
        seen.append((model, str(spec.normalization)))
        return SimpleNamespace(features=None, feature_tasks=None, to_dict=lambda: {"model": model})

    monkeypatch.setattr(learning, "evaluate_meta", evaluate_meta)
    monkeypatch.setattr(learning.Run, "load_model", lambda self, path=None, device="auto": str(path or "model.zip"))
    learning._evaluate(folder, "TrMRL-PointGoal-v0", None, features=False, model=learning.BEST_MODEL)
    learning._evaluate(folder, "TrMRL-PointGoal-v0", None, features=False)
    assert seen == [
        (str(folder / "best" / "best_model.zip"), str(folder / "best" / "best_model_vecnormalize.pkl")),
        ("model.zip", str(folder / "vecnormalize.pkl")),
    ]
    final_key, final_file = learning._cache_file(folder, ["x"])
    best_key, best_file = learning._cache_file(folder, ["x"], learning.BEST_MODEL)
    assert final_file != best_file and "best/best_model.zip" in best_key and "best_model" not in final_key


def test_metaworld_rows_get_the_papers_metaworld_protocol(
    learning: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """MetaWorld rows also get the official code's MetaEvaluator protocol (sampled actions), in its own cache entry."""
    from sb3_trmrl.evaluation import MetaEvalResult

    folder = _config(tmp_path / "run", {})
    _model_zip(folder / "model.zip", 2000)
    seen: list[dict[str, object]] = []

    def evaluate_meta(model: str, spec: MetaTestSpec, **kwargs: object) -> MetaEvalResult:
        seen.append(spec.protocol.kwargs())
        env_id, n_episodes = spec.env_id, spec.n_episodes
        success = [0.0] * 10 + [1.0] * (n_episodes - 10) if n_episodes > 10 else [0.5] * n_episodes
        return MetaEvalResult(
            env_id,
            "test",
            1,
            n_episodes,
            [0.0] * n_episodes,
            [0.0] * n_episodes,
            success,
            [0.0] * n_episodes,
            [],
            [],
            n_exploration_episodes=spec.protocol.n_exploration_episodes,
        )

    monkeypatch.setattr(learning, "evaluate_meta", evaluate_meta)
    monkeypatch.setattr(learning.Run, "load_model", lambda self, path=None, device="auto": "model")
    entry: dict[str, object] = {}
    learning._add_paper_metaworld_success(entry, folder, "TrMRL-PointGoal-v0")
    assert entry == {} and seen == []  # not MetaWorld: nothing
    learning._add_paper_metaworld_success(entry, folder, "TrMRL-ML1-Reach-Fresh-v0")
    assert {k: seen[0][k] for k in ("n_tasks", "n_episodes", "deterministic", "n_exploration_episodes")} == {
        "n_tasks": 10,
        "n_episodes": 20,
        "deterministic": False,
        "n_exploration_episodes": 10,
    }
    assert entry["paper_metaworld_success"] == [1.0]  # the evaluation episodes only
    assert entry["paper_metaworld_success_per_episode"] == [[0.0] * 10 + [1.0] * 10]
    paper = learning._evaluate(folder, "TrMRL-ML1-Reach-Fresh-v0", None, features=False)
    assert seen[1]["n_episodes"] == 6 and seen[1]["deterministic"] is True and paper.success_per_episode == [0.5] * 6
    learning._add_paper_metaworld_success(entry, folder, "TrMRL-ML1-Reach-Fresh-v0")
    assert len(seen) == 2 and entry["paper_metaworld_success"] == [1.0, 1.0]  # cached apart from the paper test
    summary = learning.summarize({"trmrl": {"meta_test_returns": [[0.0]], **entry}})
    assert summary["trmrl"]["paper_metaworld_success_mean"] == 1.0


def test_key_values() -> None:
    from sb3_trmrl.arguments import key_values

    assert key_values(["velocity_range:(3,4)", "train_goals:'fresh'"], strings=False) == {
        "velocity_range": (3, 4),
        "train_goals": "fresh",
    }
    with pytest.raises(ValueError, match=r"'train_goals:fresh': 'fresh' is not a Python literal"):
        key_values(["train_goals:fresh"], strings=False)
    with pytest.raises(ValueError, match="Expected key:value, got 'gamma'"):
        key_values(["gamma"])
    policy = "dict(preset='cpu', value_function='shared')"  # the zoo's policy_kwargs are such strings
    assert key_values([f"policy_kwargs:{policy}", "gamma:0.9"]) == {
        "policy_kwargs": policy,
        "gamma": 0.9,
    }


def test_checkpoint_curve_picks_checkpoints_in_step_order(tmp_path: Path) -> None:
    module = _script("checkpoint_curve")
    (tmp_path / "checkpoints").mkdir()
    for steps in (900_000, 1_000_000, 1_100_000, 2_000_000):
        (tmp_path / "checkpoints" / f"rl_model_{steps}_steps.zip").touch()
        (tmp_path / "checkpoints" / f"rl_model_vecnormalize_{steps}_steps.pkl").touch()
    # numeric order (a string sort would put 1,100,000 before 900,000), the range inclusive at both ends
    assert [steps for steps, _ in module.checkpoints(tmp_path)] == [900_000, 1_000_000, 1_100_000, 2_000_000]
    assert [steps for steps, _ in module.checkpoints(tmp_path, 1_000_000, 1_100_000)] == [1_000_000, 1_100_000]
    with pytest.raises(SystemExit, match=r"No checkpoint of .* from 3000000 steps on"):
        module.checkpoints(tmp_path, 3_000_000)


@pytest.fixture(scope="module")
def compare() -> ModuleType:
    return _script("compare_variants")


def _report(trmrl_returns: list[list[float]], budget: int = 2_000_000, **extra: Any) -> dict[str, Any]:
    methods = {
        "trmrl": {"seeds": list(range(len(trmrl_returns))), "meta_test_returns": trmrl_returns},
        "mlp": {"seeds": [0], "meta_test_returns": [[-200.0, -210.0]], "ood_returns": [[-500.0, -510.0]]},
    }
    return {"env_id": "TrMRL-HalfCheetahVel-v0", "budget_steps": budget, "methods": methods, **extra}


def test_compare_variants_reads_episode_1_per_seed(compare: ModuleType, tmp_path: Path) -> None:
    base = _report([[-150.0, -100.0], [-50.0, -60.0]])
    variant = _report([[-120.0, -1.0]], params={"n_envs": 20})
    rows = compare.variant_rows([("ppo.yml", base), ("n_envs 20", variant)], "trmrl")
    assert [row["episode_1"] for row in rows] == [[-150.0, -50.0], [-120.0]]
    assert rows[0]["episode_1_mean"] == -100.0 and rows[1]["params"] == {"n_envs": 20}
    assert rows[0]["ood_episode_1"] == [] and rows[0]["ood_episode_1_mean"] is None
    reference = compare.references(base, "trmrl")
    assert reference == {"mlp": {"episode_1_mean": -200.0, "ood_episode_1_mean": -500.0}}
    # trmrl's validated pick is another model of the compared runs, not a baseline; another method is one
    validated = {"seeds": [0], "meta_test_returns": [[-90.0]]}
    extra = {**base, "methods": {**base["methods"], "trmrl_best": validated, "trmrl_paper": validated}}
    assert sorted(compare.references(extra, "trmrl")) == ["mlp", "trmrl_paper"]
    text = compare.table(rows, reference)
    assert "| n_envs 20 | [0] | -120.0 | -120.0 | - | - |" in text and "| mlp (reference) |" in text
    compare.plot(rows, reference, tmp_path / "v.png", "test")
    assert (tmp_path / "v.png").stat().st_size > 0


def test_compare_variants_refuses_incomparable_reports(compare: ModuleType) -> None:
    base = _report([[-150.0]])
    with pytest.raises(SystemExit, match=r"'longer' is TrMRL-HalfCheetahVel-v0 at 5000000 steps"):
        compare.variant_rows([("base", base), ("longer", _report([[-1.0]], budget=5_000_000))], "trmrl")
    with pytest.raises(SystemExit, match=r"no method 'rl2'"):
        compare.variant_rows([("base", base)], "rl2")


TINY_PPO: dict[str, Any] = {"n_envs": 1, "n_steps": 40, "batch_size": 40, "n_epochs": 1}
"""One 40-step rollout and one update: the smallest run ``train`` finishes, for the scripts that read a run folder."""


@pytest.fixture(scope="module")
def tiny_cheetah_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished (40-step) TrMRL-HalfCheetahVel-v0 run folder, for the scripts that read one."""
    from sb3_trmrl.training import train

    _, run = train(
        "TrMRL-HalfCheetahVel-v0",
        n_timesteps=40,
        log_folder=tmp_path_factory.mktemp("runs"),
        progress_bar=False,
        verbose=0,
        overrides=TINY_PPO,
    )
    return Path(run.folder)


@pytest.mark.mujoco
def test_velocity_tracking_reports_every_held_out_task(tiny_cheetah_run: Path, tmp_path: Path) -> None:
    module = _script("velocity_tracking")
    result = module.velocity_tracking(tiny_cheetah_run, n_tasks=3, env_kwargs={"velocity_range": (3, 4)})
    assert len(result["goal_velocity"]) == len(result["mean_velocity"]) == 3
    assert all(3 <= goal <= 4 for goal in result["goal_velocity"])  # the OOD range reached the envs
    assert result["top_speed"] == max(result["mean_velocity"]) and result["method"] == "trmrl"
    module.plot([result], tmp_path / "v.png", "test")
    assert (tmp_path / "v.png").stat().st_size > 0


@pytest.fixture(scope="module")
def merge() -> ModuleType:
    return _script("merge_reports")


def test_merge_reports_joins_seeds_and_keeps_each_methods_params(merge: ModuleType, tmp_path: Path) -> None:
    trmrl = _report([[-150.0, -100.0], [-50.0, -60.0]], params={"n_envs": 20}, wall_time_s={"trmrl:0": 1.0})
    trmrl["methods"].pop("mlp")
    mlp = _report([[-1.0]], params={"n_envs": 20}, wall_time_s={"mlp:1": 2.0}, commands="python learning.py b")
    mlp["methods"].pop("trmrl")
    mlp["methods"]["mlp"]["seeds"] = [1]
    rl2 = {**_report([[0.0]]), "params": {"n_envs": 20, "batch_size": 8000}}
    rl2["methods"] = {"rl2": {"seeds": [0], "meta_test_returns": [[-90.0, -80.0]], "reward_per_step_first_seed": [1.0] * 4}}
    report = merge.merge([("a.json", trmrl), ("b.json", mlp), ("c.json", rl2)])
    early = _report([[-7.0]], params={"n_envs": 20})
    early["methods"] = {"mlp": {"seeds": [0], "meta_test_returns": [[-9.0, -9.0]], "ood_returns": [[-8.0, -8.0]]}}
    joined = merge.merge([("b.json", mlp), ("e.json", early)])["methods"]["mlp"]
    assert joined["seeds"] == [0, 1] and joined["meta_test_returns"] == [[-9.0, -9.0], [-200.0, -210.0]]  # rows follow seeds
    assert joined["ood_returns"] == [[-8.0, -8.0], [-500.0, -510.0]]
    assert report["methods"]["trmrl"]["seeds"] == [0, 1] and report["methods"]["mlp"]["seeds"] == [1]
    assert report["methods"]["rl2"]["params"] == {"n_envs": 20, "batch_size": 8000}
    assert report["methods"]["mlp"]["ood_returns"] == [[-500.0, -510.0]]
    assert report["summary"]["trmrl"]["episode_1_mean"] == -100.0 and report["summary"]["rl2"]["episodes_mean"] == -85.0
    assert report["wall_time_s"] == {"trmrl:0": 1.0, "mlp:1": 2.0} and report["merged_from"] == ["a.json", "b.json", "c.json"]
    adaptation = merge.seed_adaptation(report)
    assert adaptation["trmrl (2 seeds, std over seeds)"]["returns_per_episode"] == [-100.0, -80.0]
    assert adaptation["trmrl (2 seeds, std over seeds)"]["returns_std_per_episode"] == [50.0, 20.0]
    online = merge.first_seed_online(report)
    assert online == {"rl2 (seed 0)": {"reward_per_step": [1.0, 1.0, 1.0, 1.0]}}  # 2 of 2 episodes shown
    # a merged report merges again (its methods carry their params; one table-wide params when they agree)
    again = merge.merge([("m.json", report), ("d.json", {**_report([[3.0, 4.0]]), "methods": {}})])
    assert again["methods"]["rl2"]["params"] == {"n_envs": 20, "batch_size": 8000} and "params" not in again
    same = merge.merge([("a.json", trmrl), ("b.json", mlp)])
    assert same["params"] == {"n_envs": 20} and same["machine"] == []


def test_merge_reports_joins_validated_rows(merge: ModuleType) -> None:
    rule = "best/ (MetaEvalCallback): ... 50 training-distribution tasks x 1 episodes"
    pieces = []
    for seed, steps in ((3, 1_900_000), (4, 1_500_000)):
        piece = _report([[1.0]])
        piece["methods"] = {
            "trmrl_best": {
                "seeds": [seed],
                "selection": rule,
                "meta_test_returns": [[4000.0 + seed]],
                "meta_test_success": [[0.9 + seed / 100]],
                "selected_steps": [steps],
                "validation_score": [0.96],
                "validation_curve": [[[steps, 0.96]]],
            }
        }
        pieces.append((f"s{seed}.json", piece))
    row = merge.merge(pieces[::-1])["methods"]["trmrl_best"]
    assert row["seeds"] == [3, 4] and row["selected_steps"] == [1_900_000, 1_500_000]  # follow the seeds
    assert row["validation_curve"] == [[[1_900_000, 0.96]], [[1_500_000, 0.96]]] and row["selection"] == rule
    pieces[1][1]["methods"]["trmrl_best"]["selection"] = "another rule"
    with pytest.raises(SystemExit, match=r"trmrl_best is selected by 'another rule' in s4.json"):
        merge.merge(pieces)
    del pieces[1][1]["methods"]["trmrl_best"]["selection"]  # a row without a rule does not join one with a rule
    with pytest.raises(SystemExit, match=r"trmrl_best is selected by None in s4.json"):
        merge.merge(pieces)


def test_merge_reports_refuses_tables_that_do_not_join(merge: ModuleType) -> None:
    base = _report([[-150.0]], params={"n_envs": 20})
    with pytest.raises(SystemExit, match=r"b.json has budget_steps 5000000, a.json has 2000000"):
        merge.merge([("a.json", base), ("b.json", _report([[-1.0]], budget=5_000_000, params={"n_envs": 20}))])
    with pytest.raises(SystemExit, match=r"trmrl seed 0 appears twice"):
        merge.merge([("a.json", base), ("b.json", base)])
    other = _report([[-1.0]])
    other["methods"] = {"trmrl": {"seeds": [5], "meta_test_returns": [[-1.0]]}}
    with pytest.raises(SystemExit, match=r"trmrl has params \{\} in b.json but \{'n_envs': 20\} in a.json"):
        merge.merge([("a.json", base), ("b.json", other)])
    # no env_kwargs key (older reports) is no env kwargs; OOD settings must agree where both record them
    other["params"] = {"n_envs": 20}
    merge.merge([("a.json", {**base, "env_kwargs": {}}), ("b.json", other)])
    with pytest.raises(SystemExit, match=r"b.json has ood \{'velocity_range': \[3, 4\]\}"):
        merge.merge([("a.json", {**base, "ood": {}}), ("b.json", {**other, "ood": {"velocity_range": [3, 4]}})])
    late = _report([[-1.0]], params={"n_envs": 20})
    late["methods"] = {"oracle": {"seeds": [0], "meta_test_returns": [[-1.0]]}}
    with pytest.raises(SystemExit, match=r"b.json has ood .* a.json has \{\}"):  # the first piece records none
        merge.merge([("c.json", late), ("a.json", {**base, "ood": {}}), ("b.json", {**other, "ood": {"v": 1}})])
    # a piece without OOD returns would shift the OOD rows against the seeds
    no_ood = _report([[-2.0]], params={"n_envs": 20})
    no_ood["methods"] = {"mlp": {"seeds": [7], "meta_test_returns": [[-2.0, -2.0]]}}
    with pytest.raises(SystemExit, match=r"mlp: 1 ood_returns for 2 seeds"):
        merge.merge([("a.json", base), ("b.json", no_ood)])

    # MetaWorld pieces: the sampled-action protocol is checked where recorded, and a piece without its rows is refused
    paper = "10 held-out tasks, ..."
    mw_a = {**_report([[-1.0]]), "paper_metaworld_protocol": paper}
    mw_a["methods"] = {"trmrl": {"seeds": [3], "meta_test_returns": [[1.0]], "paper_metaworld_success": [0.9]}}
    mw_b = {**_report([[-1.0]]), "paper_metaworld_protocol": paper}
    mw_b["methods"] = {"trmrl": {"seeds": [4], "meta_test_returns": [[2.0]], "paper_metaworld_success": [0.8]}}
    joined = merge.merge([("a.json", mw_a), ("b.json", mw_b)])
    assert joined["paper_metaworld_protocol"] == paper and joined["methods"]["trmrl"]["paper_metaworld_success"] == [0.9, 0.8]
    assert joined["summary"]["trmrl"]["paper_metaworld_success_mean"] == pytest.approx(0.85)
    assert "paper_metaworld_protocol" not in merge.merge([("a.json", base)])
    with pytest.raises(SystemExit, match=r"b.json has paper_metaworld_protocol 'other', a.json has '10 held-out"):
        merge.merge([("a.json", mw_a), ("b.json", {**mw_b, "paper_metaworld_protocol": "other"})])
    old_piece = {k: v for k, v in mw_b.items() if k != "paper_metaworld_protocol"}
    old_piece["methods"] = {"trmrl": {"seeds": [4], "meta_test_returns": [[2.0]]}}  # reported before the protocol
    with pytest.raises(SystemExit, match=r"trmrl: 1 paper_metaworld_success for 2 seeds"):
        merge.merge([("a.json", mw_a), ("b.json", old_piece)])


def test_episode_differences_are_paired_and_clustered_by_task() -> None:
    module = _script("episode_differences")
    # tasks spread widely, the paired difference is exactly -2 in every trial: a zero-width interval
    returns = np.array([[[100.0, 98.0], [-50.0, -52.0], [7.0, 5.0]]])
    out = module.episode_differences(returns)
    assert out["mean"] == [-2.0] and out["ci_low"] == out["ci_high"] == [-2.0] and out["n_tasks"] == 3
    # per-task differences 1, -1, 3, -3: standard error sqrt(20 / 3) / 2 = 1.291, t(3) quantile 3.182
    noisy = module.episode_differences(np.array([[[0.0, 1.0], [0.0, -1.0], [0.0, 3.0], [0.0, -3.0]]]))
    assert noisy["mean"] == [0.0] and noisy["stderr"][0] == pytest.approx(1.2910, abs=1e-4)
    assert noisy["ci_high"][0] == pytest.approx(3.1824 * 1.2910, abs=1e-3) == -noisy["ci_low"][0]
    # two seeds of one task count once: their differences are averaged before the spread over tasks
    seeds = np.array([[[0.0, 2.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 2.0]]])
    assert module.episode_differences(seeds)["stderr"] == [0.0]
    with pytest.raises(ValueError, match=r"shape \(1, 1, 2\)"):
        module.episode_differences(np.array([[[0.0, 1.0]]]))


@pytest.mark.mujoco
def test_episode_differences_pool_every_seed_and_task(tiny_cheetah_run: Path, tmp_path: Path) -> None:
    module = _script("episode_differences")
    result = module.run_differences(tiny_cheetah_run, n_tasks=2, eval_seeds=2)
    assert result["eval_seeds"] == [0, module.SEED_STRIDE] and np.shape(result["returns"]) == (2, 2, 6)
    assert result["returns"][0] != result["returns"][1]  # the second seed gave new initial states
    assert len(result["differences_from_episode_1"]["mean"]) == 5  # episodes 2-6 against 1
    module.plot([result], tmp_path / "d.png", "test")
    assert (tmp_path / "d.png").stat().st_size > 0
    with pytest.raises(ValueError, match="n_tasks must be in"):
        module.run_differences(tiny_cheetah_run, n_tasks=module.SEED_STRIDE + 1, eval_seeds=1)


def test_merge_reports_reads_only_the_named_methods(merge: ModuleType, tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    path.write_text(json.dumps(_report([[-1.0]], wall_time_s={"trmrl:0": 5.0, "mlp:0": 6.0})))
    spec, report = merge.read_piece(f"{path}:mlp")
    assert spec == f"{path}:mlp" and list(report["methods"]) == ["mlp"] and report["wall_time_s"] == {"mlp:0": 6.0}
    assert list(merge.read_piece(str(path))[1]["methods"]) == ["trmrl", "mlp"]
    with pytest.raises(SystemExit, match=r"has no method 'rl2'"):
        merge.read_piece(f"{path}:mlp,rl2")


def test_closest_approach_knows_fresh_goal_runs_by_kwargs_or_id(tmp_path):
    """A fresh-goal run has no fixed train goals to spread over, whether its kwargs or its id say fresh."""
    from sb3_trmrl.training import Run

    fresh = _script("closest_approach").has_fresh_train_goals
    assert fresh(Run("TrMRL-ML1-Reach-Fresh-v0", "trmrl", "ppo", {}, 0, tmp_path))
    assert fresh(Run("TrMRL-ML1-Reach-v0", "trmrl", "ppo", {"env_kwargs": {"train_goals": "fresh"}}, 0, tmp_path))
    assert not fresh(Run("TrMRL-ML1-Reach-v0", "trmrl", "ppo", {}, 0, tmp_path))
    assert not fresh(
        Run("TrMRL-ML1-Reach-Fresh-v0", "trmrl", "ppo", {"env_kwargs": {"train_goals": "benchmark"}}, 0, tmp_path)
    )


@pytest.mark.mujoco
def test_checkpoint_curve_validates_on_the_train_split(tiny_cheetah_run: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``--split train`` evaluates each checkpoint on training-distribution tasks, never the held-out ones."""
    module = _script("checkpoint_curve")
    seen: list[str] = []

    def fake_evaluate_meta(model, spec, **kwargs):  # type: ignore[no-untyped-def]
        seen.append(spec.split)
        return SimpleNamespace(returns_per_episode=[1.0], success_per_episode=None)

    monkeypatch.setattr(module, "evaluate_meta", fake_evaluate_meta)
    checkpoint = [(40, tiny_cheetah_run / "model.zip")]
    for split in ("train", "test"):
        rows = module.evaluate_checkpoints(tiny_cheetah_run, checkpoint, n_tasks=2, n_episodes=1, seed=0, split=split)
        assert rows[0]["steps"] == 40 and rows[0]["returns_per_episode"] == [1.0]
    assert seen == ["train", "test"]


def test_learning_time_limit_stops_and_exits_for_a_rerun(
    learning: ModuleType, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--max-time``: each run trains within what is left of it; an unfinished run means no report and status 75."""
    given: list[float | None] = []
    import sb3_trmrl.training

    monkeypatch.setattr(sb3_trmrl.training, "train", lambda *args, max_time_s=None, **kwargs: given.append(max_time_s))
    args = argparse.Namespace(env_id="TrMRL-PointGoal-v0", budget=800, runs_folder=tmp_path, eval_only=False)
    args.validation_tasks, args.max_time = 0, 3600.0
    with pytest.raises(SystemExit) as stopped:
        learning._train_runs(args, [("trmrl", 0), ("mlp", 0)], {}, {}, {}, time.monotonic() - 600)
    assert stopped.value.code == learning.TIME_LIMIT_STATUS == 75
    assert len(given) == 2 and all(left is not None and 2990 < left <= 3000 for left in given)
    given.clear()
    with pytest.raises(SystemExit):  # the time is up before the first run: it still trains (one update), the next not
        learning._train_runs(args, [("trmrl", 0), ("mlp", 0)], {}, {}, {}, time.monotonic() - 3600)
    assert given == [0.0]
    given.clear()
    args.max_time = None  # no limit: the caller reports what finished, as before
    learning._train_runs(args, [("trmrl", 0)], {}, {}, {}, time.monotonic())
    assert given == [None]


def test_learning_reports_the_validated_pick_beside_the_final_model(tmp_path: Path) -> None:
    """``--validation-tasks``: the runs meta-evaluate on the train split only, and ``trmrl_best`` is their best/."""
    tiny = ["n_envs:2", "n_steps:40", "batch_size:40", "n_epochs:1"]
    output = tmp_path / "report.json"
    command = [sys.executable, str(ROOT / "benchmarks" / "learning.py"), "TrMRL-PointGoal-v0", "--budget", "800"]
    command += ["--runs", "trmrl:0", "--params", *tiny, "--runs-folder", str(tmp_path / "runs"), "--output", str(output)]
    done = subprocess.run([*command, "--validation-tasks", "2"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    report = json.loads(output.read_text())
    (folder,) = (tmp_path / "runs" / "trmrl").glob("TrMRL-PointGoal-v0_0_*")
    row = report["methods"]["trmrl_best"]
    records = [json.loads(line) for line in (folder / "meta_eval.jsonl").read_text().splitlines()]
    assert {record["split"] for record in records} == {"train"} and {record["n_tasks"] for record in records} == {2}
    with zipfile.ZipFile(folder / "best" / "best_model.zip") as archive:  # the row is best/'s model, not model.zip's
        assert row["seeds"] == [0] and row["selected_steps"] == [json.loads(archive.read("data"))["num_timesteps"]]
    assert "2 training-distribution tasks x 1 episodes" in row["selection"]
    assert len(row["meta_test_returns"][0]) == len(report["methods"]["trmrl"]["meta_test_returns"][0]) == 6
    assert set(report["summary"]) == {"trmrl", "trmrl_best"}
    # reporting the same runs without the rule is refused, not mislabelled (the other refusals: the test above)
    failed = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert failed.returncode != 0 and "give --validation-tasks 2 --validation-episodes 1" in failed.stderr


@pytest.mark.metaworld
def test_closest_approach_measures_the_model_it_is_given(tmp_path: Path) -> None:
    """``--model`` plays that model with the stats saved beside it; the object's numbers hang together."""
    import shutil

    from sb3_trmrl.training import train

    tiny = {**TINY_PPO, "env_kwargs": {"episode_length": 40}}
    _, run = train(  # two rollouts, checkpointed after each update
        "TrMRL-ML1-Push-v0", n_timesteps=80, log_folder=tmp_path, progress_bar=False, verbose=0, save_freq=40, overrides=tiny
    )
    folder = Path(run.folder)
    module = _script("closest_approach")
    final = module.closest_approach(str(folder), "test", 1)
    copy = folder / "checkpoints" / "rl_model_999_steps.zip"  # the final model and its stats, as a checkpoint
    shutil.copy(folder / "model.zip", copy)
    shutil.copy(folder / "vecnormalize.pkl", folder / "checkpoints" / "rl_model_vecnormalize_999_steps.pkl")
    assert module.closest_approach(str(folder), "test", 1, model_path=str(copy)) == final
    earlier = module.closest_approach(str(folder), "test", 1, model_path=str(copy.with_name("rl_model_40_steps.zip")))
    assert earlier["final_hand"] != final["final_hand"]  # the model after the first update, not the second
    assert final["closest_m"][0] <= min(final["first_m"][0], final["final_m"][0])
    hand, puck = np.array(final["final_hand"][0]), np.array(final["final_object"][0])
    assert final["final_hand_to_object_m"][0] == pytest.approx(float(np.linalg.norm(hand - puck)))
    assert final["final_m"][0] == pytest.approx(float(np.linalg.norm(puck - np.array(final["goal"][0]))), abs=1e-6)


def _ablation_piece(seeds: dict[str, list[int]], steps: list[int], offset: float) -> dict[str, Any]:
    """An ablation report of the T-Fixup study with linear curves and meta-tests ``offset`` + the seed."""
    return {
        "study": "tfixup",
        "env_id": "TrMRL-PointGoal-v0",
        "budget_steps": 100,
        "metric": "m",
        "references": {"bound": -10.0},
        "command": f"piece {offset}",
        "machine": {"threads": 1},
        "variants": [
            {
                "label": label,
                "params": {"policy_kwargs": {"tfixup": label == "tfixup"}},
                "seeds": list(label_seeds),
                "steps": steps,
                "curves": [[float(step) for step in steps] for _ in label_seeds],
                "final": [offset + seed for seed in label_seeds],
                "end_of_training": [offset + seed for seed in label_seeds],
                "train_seconds": [1.0 for _ in label_seeds],
            }
            for label, label_seeds in seeds.items()
        ],
    }


def test_merged_ablation_reports_join_the_seeds_and_recompute_the_statistics() -> None:
    module = _script("merge_ablation_reports")
    old = _ablation_piece({"tfixup": [0, 1], "post_ln": [0, 1], "none": [0, 1]}, [10, 55, 100], 0.0)
    new = _ablation_piece({"tfixup": [2, 3, 4], "post_ln": [2, 3, 4]}, [20, 60, 100], 10.0)
    merged = module.add_statistics(module.merge([old, new], ["old.json", "new.json"]))
    tfixup = next(variant for variant in merged["variants"] if variant["label"] == "tfixup")
    assert tfixup["seeds"] == [0, 1, 2, 3, 4] and tfixup["final"] == [0.0, 1.0, 12.0, 13.0, 14.0]
    assert tfixup["steps"] == [10, 55, 100] and tfixup["curves"][2] == [20.0, 55.0, 100.0]  # onto the first grid
    pair = next(row for row in merged["comparisons"] if (row["a"], row["b"], row["measure"]) == ("tfixup", "post_ln", "final"))
    assert (pair["n_a"], pair["n_b"]) == (5, 5)  # the statistics are over every seed of both pieces
    assert [piece["file"] for piece in merged["pieces"]] == ["old.json", "new.json"]
    with pytest.raises(ValueError, match=r"new\.json: variant 'tfixup' seeds \[0\] are in an earlier piece too"):
        module.merge([old, _ablation_piece({"tfixup": [0]}, [10, 100], 0.0)], ["old.json", "new.json"])
    other = _ablation_piece({"tfixup": [5]}, [10, 100], 0.0)
    other["variants"][0]["params"] = {"policy_kwargs": {"tfixup": False}}
    with pytest.raises(ValueError, match=r"new\.json: variant 'tfixup' has params"):
        module.merge([old, other], ["old.json", "new.json"])
    larger = _ablation_piece({"tfixup": [2, 5], "post_ln": [2]}, [10, 55, 100], 20.0)
    taken = module.merge([old, module.select(larger, "tfixup=5")], ["old.json", "larger.json#tfixup=5"])
    assert next((v["label"], v["seeds"], v["final"]) for v in taken["variants"]) == ("tfixup", [0, 1, 5], [0.0, 1.0, 25.0])
    with pytest.raises(ValueError, match=r"variant 'tfixup' has no seeds \[7\] \(it has \[2, 5\]\)"):
        module.select(larger, "tfixup=7")
    with pytest.raises(ValueError, match=r"no variants \['pre_ln'\] in the piece"):
        module.select(larger, "pre_ln=2")
    with pytest.raises(ValueError, match=r"new\.json: budget_steps 200 differs from old\.json's 100"):
        module.merge([old, {**other, "budget_steps": 200}], ["old.json", "new.json"])


def test_main_statistics_rebuild_from_the_committed_reports(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every env of the committed ``main_statistics.json`` comes out of the reports it names, as they are committed."""
    statistics = _script("main_statistics")
    committed = json.loads((ROOT / "benchmarks" / "results" / "main_statistics.json").read_text())
    monkeypatch.chdir(ROOT)  # the file names its reports relative to the repository
    for name, env in committed["envs"].items():
        rebuilt = statistics.env_statistics(name, [Path(path) for path in env["reports"]])
        assert json.loads(json.dumps(rebuilt)) == env, name
