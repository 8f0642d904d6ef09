"""Why the tuned fixed PID's surge force chatters in the steady state: a few variants of the loop.

Each variant changes one element of the closed loop (the rotor lag, the thruster saturation, the
derivative filter, the anti-windup, the control step, the surge poles) and runs the tuned PID
(``fixed_pid_poles()``) on the same ``--episodes`` full-horizon episodes of ``--scenario``. Per
variant it prints the normalised return, the steady-state mean ``|dW|`` per step (steps 200..500)
of the delivered surge force and of the commanded one, the share of steady-state steps whose
surge change reverses the previous one's sign (1.0: a period-2 limit cycle at the control rate),
the share of steps with a saturated thruster command, and the frequency score of the surge force.
It also prints the spectral radius of the linearised discrete surge loop (the PID with its
filtered derivative, the rotor lag and the vehicle's surge inertia; the damping is left out).
The reading: docs/design-notes.md#pid-steady-state-chatter. Run (one core, about a minute)::

    OMP_NUM_THREADS=1 nice -n 15 .venv/bin/python -m experiments.pid_chatter --scenario s3
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np
import torch
from torchrl.envs.transforms import Transform

from torchrl_bier.envs import PIDConfig, RexROV2Params, fixed_pid_poles, make_uuv_env
from torchrl_bier.envs.control_quality import frequency_score
from torchrl_bier.envs.metrics import normalised_return, scenario_seed
from torchrl_bier.envs.pid import pole_placement_gains

WINDOW = (200, 500)


def _surge_scaled(poles: torch.Tensor, factor: float) -> torch.Tensor:
    out = poles.clone()
    out[:3] = out[:3] * factor
    return out


def variants() -> dict[str, dict]:
    """``{name: settings}``: ``params``, ``pid_config``, ``dt`` and ``poles`` of each run."""
    p, c, poles = RexROV2Params(), PIDConfig(), fixed_pid_poles(torch.float64)
    big = dict(max_thrust=1e6)
    return {
        "as shipped": {},
        "rotor lag 0.05 -> 0.005 s": dict(
            params=dataclasses.replace(p, thruster_time_constant=0.005)
        ),
        "rotor lag 0.05 -> 0.1 s": dict(
            params=dataclasses.replace(p, thruster_time_constant=0.1)
        ),
        "no thruster saturation": dict(params=dataclasses.replace(p, **big)),
        "no derivative filter (T_f = 0)": dict(
            pid_config=dataclasses.replace(c, derivative_filter_time=0.0)
        ),
        "derivative filter T_f 0.1 -> 0.3 s": dict(
            pid_config=dataclasses.replace(c, derivative_filter_time=0.3)
        ),
        "no anti-windup": dict(pid_config=dataclasses.replace(c, anti_windup=False)),
        "control step 0.05 -> 0.025 s": dict(dt=0.025, steps_scale=2),
        "control step 0.05 -> 0.1 s": dict(dt=0.1, steps_scale=0.5),
        "surge poles x1.5": dict(poles=_surge_scaled(poles, 1.5)),
        "surge poles x2": dict(poles=_surge_scaled(poles, 2.0)),
    }


class CommandRecorder(Transform):
    """Keeps the wrench the PID commands (the base env's ``"action"``) at every step;
    placed first in the env's transforms, its inverse runs after the PID's."""

    def __init__(self) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.commands: list[torch.Tensor] = []

    def _inv_call(self, tensordict):
        self.commands.append(tensordict.get("action").clone())
        return tensordict


def run_variant(settings: dict, *, scenario: str, episodes: int, seed: int) -> dict:
    """One variant on ``episodes`` full-horizon episodes: the figures of the module doc."""
    scale = settings.get("steps_scale", 1)
    kwargs = {k: settings[k] for k in ("params", "pid_config", "dt") if k in settings}
    env = make_uuv_env(
        scenario,
        num_envs=episodes,
        seed=scenario_seed(seed, scenario),
        terminate_on_success=False,
        max_episode_steps=int(500 * scale),
        **kwargs,
    )
    recorder = CommandRecorder()
    env.insert_transform(0, recorder)  # inverse order: it sees the PID's wrench
    commands = recorder.commands
    poles = settings.get("poles", fixed_pid_poles(torch.float64)).float()
    td = env.reset()
    action = poles.expand(episodes, 18).contiguous()
    delivered, e_l2 = [], []
    with torch.no_grad():
        for _ in range(int(500 * scale)):
            td.set("action", action)
            td = env.step(td)
            delivered.append(td.get(("next", "applied_wrench")).clone())
            e_l2.append(td.get(("next", "e_l2")).reshape(-1).clone())
            td = env.step_mdp(td)
    params = env.base_env.params
    env.close()
    w, cmd = torch.stack(delivered, 1).double(), torch.stack(commands, 1).double()
    return _figures(w, cmd, torch.stack(e_l2, 1), params, scale)


def _figures(w, cmd, e_l2, params, scale) -> dict:
    """The printed figures from the ``[N, T, 6]`` delivered and commanded wrenches."""
    lo, hi = int(WINDOW[0] * scale) - 1, int(WINDOW[1] * scale)
    dw = w[:, lo:hi, 0].diff(dim=-1)
    dcmd = cmd[:, lo:hi, 0].diff(dim=-1)
    reversal = (dw[:, 1:] * dw[:, :-1] < 0).double().mean()
    pinv = torch.linalg.pinv(torch.tensor(params.thruster_allocation_matrix.copy()))
    thrust = cmd[:, lo:hi] @ pinv.T
    saturated = (thrust.abs() >= params.max_thrust).any(-1).double().mean()
    return {
        "norm_return": float(normalised_return(e_l2).mean()),
        "dW_surge": float(dw.abs().mean()) / scale,
        "dcmd_surge": float(dcmd.abs().mean()) / scale,
        "reversals": float(reversal),
        "saturated": float(saturated),
        "freq_surge": float(frequency_score(w, (lo + 1, hi))[:, 0].mean()),
    }


def surge_loop_radius(poles, *, dt=0.05, rotor_lag=0.05, filter_time=0.1):
    """Spectral radius of the linearised discrete surge loop (damping left out) and the
    frequency (Hz) of its dominant eigenvalue.

    State ``[u, z, d, e_prev, f]`` (velocity error, integral, filtered derivative, previous
    error, surge thrust at the end of the step, a first-order lag of the command with time
    constant ``rotor_lag``, linearised: the rotor lag acts on the rotor speed, and the
    thrust is ``k |omega| omega``); the vehicle gets the step's mean thrust; the PID law
    and its discretisation as ``PolePlacementPID``'s.
    """
    inertia = float(RexROV2Params().effective_inertia[0])
    k_p, k_i, k_d = (
        float(g[0])
        for g in pole_placement_gains(
            torch.as_tensor(poles, dtype=torch.float64), torch.full((6,), inertia)
        )
    )
    a = math.exp(-dt / filter_time) if filter_time > 0 else 0.0
    b = math.exp(-dt / rotor_lag)
    c = rotor_lag / dt * (1 - b)  # the step's mean thrust: F + (f - F) c
    # step k: z' = z + dt u; d' = a d + (1-a)/dt (u - e_prev); F = -(kp u + ki z' + kd d');
    # f' = F + (f - F) b (end of the step); u' = u + dt (F + (f - F) c) / I
    g = (1 - a) / dt
    force = np.array([-(k_p + k_i * dt + k_d * g), -k_i, -k_d * a, k_d * g, 0.0])
    m = np.zeros((5, 5))
    m[1] = [dt, 1, 0, 0, 0]
    m[2] = [g, 0, a, -g, 0]
    m[3] = [1, 0, 0, 0, 0]
    m[4] = (1 - b) * force + np.array([0, 0, 0, 0, b])
    m[0] = np.array([1, 0, 0, 0, 0]) + dt / inertia * (
        (1 - c) * force + np.array([0, 0, 0, 0, c])
    )
    eig = np.linalg.eigvals(m)
    top = eig[np.argmax(np.abs(eig))]
    return float(abs(top)), float(abs(np.angle(top)) / (2 * math.pi * dt))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="s3")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    head = "norm. return  |dW_u| N  |dcmd_u| N  reversals  saturated  freq. score"
    print(f"{args.scenario}, {args.episodes} episodes, steps 200..500\n{'':36}{head}")
    for name, settings in variants().items():
        r = run_variant(
            settings, scenario=args.scenario, episodes=args.episodes, seed=args.seed
        )
        print(
            f"{name:36}{r['norm_return']:12.4f}{r['dW_surge']:10.0f}{r['dcmd_surge']:11.0f}"
            f"{r['reversals']:11.2f}{r['saturated']:11.3f}{r['freq_surge']:13.2f}"
        )
    poles = fixed_pid_poles(torch.float64)
    print(
        "\nlinearised surge loop (no damping): spectral radius (> 1: unstable), "
        "frequency of the dominant eigenvalue"
    )
    for label, kw in (
        ("as shipped", {}),
        ("rotor lag 0.005 s", dict(rotor_lag=0.005)),
        ("no derivative filter", dict(filter_time=0.0)),
        ("control step 0.025 s", dict(dt=0.025)),
    ):
        radius, hz = surge_loop_radius(poles, **kw)
        print(f"  {label:24}{radius:.3f}  {hz:.2f} Hz")
    for factor in (1.1, 1.25, 1.3, 1.4, 1.5, 2.0):
        radius, hz = surge_loop_radius(_surge_scaled(poles, factor))
        print(f"  surge poles x{factor:<10}{radius:.3f}  {hz:.2f} Hz")


if __name__ == "__main__":
    main()
