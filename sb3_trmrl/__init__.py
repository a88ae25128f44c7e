"""sb3_trmrl: TrMRL (Melo, ICML 2022) for Stable-Baselines3. Importing it registers the ``TrMRL-*`` env ids."""

import os
import sys

from sb3_trmrl.callbacks import MetaEvalCallback
from sb3_trmrl.envs import ENV_IDS, make_trial_env, register_envs, register_meta_task
from sb3_trmrl.evaluation import MetaEvalResult, evaluate_meta
from sb3_trmrl.layout import MASK_KEY, TRANSITIONS_KEY, TransitionLayout
from sb3_trmrl.meta_tests import META_TEST_PROTOCOLS, MetaTestProtocol, MetaTestSpec
from sb3_trmrl.policies import PRESETS, TrMRLPolicy, register_policy_alias
from sb3_trmrl.tasks import ContinuousTaskSampler, DiscreteTaskSampler, ListTaskSampler, MetaTaskEnv, TaskSampler
from sb3_trmrl.torch_layers import TrMRLExtractor
from sb3_trmrl.wrappers import CurrentTokenWrapper, TransitionWindowWrapper, TrialWrapper, make_meta_env

with open(os.path.join(os.path.dirname(__file__), "version.txt")) as file_handler:
    __version__ = file_handler.read().strip()

register_envs()
register_policy_alias()
if "rl_zoo3.exp_manager" in sys.modules:  # rl_zoo3.train --gym-packages sb3_trmrl: reads our studies and schedules
    from sb3_trmrl.zoo import install_decay_schedules, install_trmrl_converter

    install_trmrl_converter()
    install_decay_schedules()

__all__ = [
    "ENV_IDS",
    "MASK_KEY",
    "META_TEST_PROTOCOLS",
    "PRESETS",
    "TRANSITIONS_KEY",
    "ContinuousTaskSampler",
    "CurrentTokenWrapper",
    "DiscreteTaskSampler",
    "ListTaskSampler",
    "MetaEvalCallback",
    "MetaEvalResult",
    "MetaTaskEnv",
    "MetaTestProtocol",
    "MetaTestSpec",
    "TaskSampler",
    "TrMRLExtractor",
    "TrMRLPolicy",
    "TransitionLayout",
    "TransitionWindowWrapper",
    "TrialWrapper",
    "__version__",
    "evaluate_meta",
    "make_meta_env",
    "make_trial_env",
    "register_meta_task",
]
