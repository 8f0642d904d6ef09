"""The RexROV2 UUV environment, its pole-placement PID, the paper's observation and evaluation.

Re-exports only; see the modules for the documentation. Importing this package also
registers the Gymnasium environment ``"torchrl_bier/RexROV2-v0"``
(:mod:`~torchrl_bier.envs.gym_registration`).
"""

from torchrl_bier.envs.baseline import (
    fixed_pid_metadata,
    fixed_pid_poles,
    residual_base_poles,
)
from torchrl_bier.envs.factory import make_uuv_env
from torchrl_bier.envs.gym_registration import GYM_ENV_ID, register_envs
from torchrl_bier.envs.metrics import (
    episode_rmse,
    evaluate_controller,
    mean_step_rmse,
    normalised_return,
    run_episodes,
    time_to_success,
)
from torchrl_bier.envs.observation import OBSERVATION_LAYOUT, UUVObservation
from torchrl_bier.envs.params import RexROV2Params, RexROV2Tensors
from torchrl_bier.envs.pid import PIDConfig, PolePlacementPID
from torchrl_bier.envs.rexrov2 import RexROV2Env
from torchrl_bier.envs.scenarios import (
    SCENARIOS,
    TABLE_SCENARIOS,
    Scenario,
    get_scenario,
    sample_scenario,
)
from torchrl_bier.envs.task import UUVTaskConfig

__all__ = [
    "GYM_ENV_ID",
    "OBSERVATION_LAYOUT",
    "PIDConfig",
    "PolePlacementPID",
    "RexROV2Env",
    "RexROV2Params",
    "RexROV2Tensors",
    "SCENARIOS",
    "TABLE_SCENARIOS",
    "Scenario",
    "UUVObservation",
    "UUVTaskConfig",
    "episode_rmse",
    "evaluate_controller",
    "fixed_pid_metadata",
    "fixed_pid_poles",
    "residual_base_poles",
    "get_scenario",
    "make_uuv_env",
    "mean_step_rmse",
    "normalised_return",
    "register_envs",
    "run_episodes",
    "sample_scenario",
    "time_to_success",
]
