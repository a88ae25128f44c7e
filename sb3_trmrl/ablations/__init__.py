"""The paper's ablation studies (Melo 2022, Appendix D) as grid studies that many machines share.

``sb3-trmrl ablate STUDY ENV_ID`` works through the unfinished (variant, seed) points of a study's grid on a
fault-tolerant Optuna study (:mod:`sb3_trmrl.studies`): start it on several machines with one shared storage and they
share the grid; a killed worker's point is re-run by the next worker and resumes from its last checkpoint. Each point
is an ordinary run folder (``sb3-trmrl evaluate`` / ``plot`` read it). ``--report OUT.json`` writes the finished
points' learning curves (mean and 95 % bootstrap interval over seeds) and held-out meta-tests, and ``OUT.png``.
"""

from __future__ import annotations

from sb3_trmrl.ablations.cli import main
from sb3_trmrl.ablations.grid import STUDIES, AblationStudy, Variant, study_variants
from sb3_trmrl.ablations.reports import report
from sb3_trmrl.ablations.runner import run_points
from sb3_trmrl.ablations.status import point_status

__all__ = ["STUDIES", "AblationStudy", "Variant", "main", "point_status", "report", "run_points", "study_variants"]
