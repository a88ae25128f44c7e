"""sb3_trmrl.plots: what the plots say about the runs they draw."""

from __future__ import annotations

import json
from pathlib import Path

from sb3_trmrl.plots import format_env_steps, meta_eval_title


def _run(folder: Path, *splits: str) -> Path:
    """A run folder whose ``meta_eval.jsonl`` has one record per split."""
    folder.mkdir()
    lines = [json.dumps({"timesteps": 100 * (k + 1), "split": split}) for k, split in enumerate(splits)]
    (folder / "meta_eval.jsonl").write_text("".join(line + "\n" for line in lines))
    return folder


def test_meta_eval_title_names_the_split(tmp_path: Path) -> None:
    held_out, validated = _run(tmp_path / "test", "test", "test"), _run(tmp_path / "train", "train")
    assert meta_eval_title([held_out]) == "Meta-test (held-out tasks)"
    assert meta_eval_title([validated]) == "Validation (training-distribution tasks)"
    assert meta_eval_title([held_out, validated]) == "Meta-evaluation (held-out or training-distribution tasks)"
    assert meta_eval_title([tmp_path / "no_log"]) == "Meta-test (held-out tasks)"


def test_format_env_steps() -> None:
    assert [format_env_steps(x) for x in (0, 500, 20_000, 800_000, 1_000_000, 1_250_000, 2e7)] == [
        "0",
        "500",
        "20k",
        "800k",
        "1M",
        "1.25M",
        "20M",
    ]
