"""The wheel is the product: built, installed into a fresh folder and used from outside the repository."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_installed_wheel_trains_from_its_own_configs(tmp_path):
    dist, site, work = tmp_path / "dist", tmp_path / "site", tmp_path / "work"
    work.mkdir()
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check"]
    subprocess.run([*pip, "wheel", str(ROOT), "--no-deps", "--no-build-isolation", "-q", "-w", str(dist)], check=True)
    (wheel,) = dist.glob("sb3_trmrl-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for config in ("ppo.yml", "ppo_paper.yml", "ppo_mlp.yml", "ppo_oracle.yml", "ppo_lstm.yml"):
        assert f"sb3_trmrl/zoo_configs/{config}" in names
    sources = {path.relative_to(ROOT).as_posix() for path in (ROOT / "sb3_trmrl").rglob("*.py")}
    shipped = {name for name in names if name.startswith("sb3_trmrl/") and name.endswith(".py")}
    assert sources - shipped == set(), "modules missing from the wheel (setup.cfg's packages)"
    assert shipped - sources == set(), "modules in the wheel that the source tree lacks (a stale build/: make clean)"
    subprocess.run([*pip, "install", "--no-deps", "-q", "--target", str(site), str(wheel)], check=True)
    environment = {**os.environ, "PYTHONPATH": str(site)}
    script = (
        "import sb3_trmrl, sb3_trmrl.training as training; print(sb3_trmrl.__file__); print(training.CONFIG_DIR)\n"
        "from sb3_trmrl.cli import main\n"
        "main(['train', 'TrMRL-PointGoal-v0', '--timesteps', '640', '--no-progress', '--verbose', '0'])\n"
    )
    result = subprocess.run([sys.executable, "-c", script], cwd=work, env=environment, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    package_file, config_dir = result.stdout.splitlines()[:2]
    assert package_file.startswith(str(site)) and config_dir == str(site / "sb3_trmrl" / "zoo_configs")
    assert (work / "logs" / "trmrl" / "TrMRL-PointGoal-v0_0" / "model.zip").exists()
