"""The RexROV2 UUV environment, its pole-placement PID, the paper's observation and evaluation.

Re-exports only; see the modules for the documentation.
"""
from torchrl_bier.envs.params import RexROV2Params, RexROV2Tensors
from torchrl_bier.envs.pid import PIDConfig, PolePlacementPID
from torchrl_bier.envs.observation import OBSERVATION_LAYOUT, UUVObservation
from torchrl_bier.envs.scenarios import SCENARIOS, Scenario, get_scenario, sample_scenario
from torchrl_bier.envs.task import UUVTaskConfig
from torchrl_bier.envs.baseline import fixed_pid_metadata, fixed_pid_poles

__all__ = [
    "OBSERVATION_LAYOUT",
    "PIDConfig",
    "PolePlacementPID",
    "RexROV2Params",
    "RexROV2Tensors",
    "SCENARIOS",
    "Scenario",
    "UUVObservation",
    "UUVTaskConfig",
    "fixed_pid_metadata",
    "fixed_pid_poles",
    "get_scenario",
    "sample_scenario",
]
