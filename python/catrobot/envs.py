"""``CatRobotEnv`` (a ``gymnasium.Env``) and ``CatRobotVectorEnv`` (a
``gymnasium.vector.VectorEnv``) over the Rust env.

Both take the same arguments:

* ``preset``: ``"paper"`` (the exact 2 m drop) or ``"robust"`` (randomised
  releases and robots).
* ``action_mode``: ``"normalized"`` (default: each servo's rate in [-1, 1] of
  its limit, what trainers expect) or ``"servo_rates"`` (rad/s at the servo).
* ``reward``: a dict of reward weights laid over the defaults, named as
  ``env/src/reward.rs`` names them (``energy_per_j``, ``success``, ...).
* ``landing``: ``None`` (the episode ends at touch-down), ``True`` (the rapier
  landing with its defaults) or a dict of landing settings
  (``stall_torque_nm``, ``servos="follow"``, ...); the episode then goes on for
  the landing's ``duration_s`` after touch-down.
* ``render_mode``: ``None`` or ``"rgb_array"``: ``render()`` then returns
  the robot from a fixed camera, a 600 × 480 × 3 uint8 image (height × width × RGB) (the renderer
  of ``policies animate``).

Observations are the 32 float32 values of ``catrobot.OBS_NAMES`` (19
``[sensor]``, then 8 ``[privileged]``, then 5 ``[estimate]``), each
tagged: ``[sensor]`` (the robot's own sensors), ``[privileged]`` (exact
simulation state) or ``[estimate]`` (computed by the robot's firmware from its
sensors). In the ``robust`` preset the sensors carry their errors (gyro noise
and bias, attitude error, encoder quantisation), and each servo's rate and
acceleration limits and the control latency are drawn per release, as in
Rust (``env/src/sensors.rs``); ``paper`` is exact. An
episode is terminated at touch-down (or at the landing's end) and truncated at
1.5 s in the air. The last step's ``info`` holds the outcome: ``flip_deg``,
``tilt_front_deg``, ``tilt_back_deg``, ``energy_j`` and its parts ``w1_j``
(twist), ``w2_j`` (legs), ``w7_j`` (waist), ``landing_ready``, ``success``,
``touchdown_s``, ``first_contact``, ``episode_return``, ``episode_length`` and,
with the landing, ``landing``.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from catrobot import _catrobot

CONTROL_HZ = 50


def _landing_args(landing: Any) -> dict:
    if landing is None or landing is False:
        return {"landing": None, "use_landing": False}
    if landing is True:
        return {"landing": None, "use_landing": True}
    if isinstance(landing, dict):
        return {"landing": landing, "use_landing": True}
    raise ValueError(f"landing must be None, True or a dict, got {landing!r}")


def _box(space: tuple) -> spaces.Box:
    low, high, _names = space
    return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


RENDER_MODES = ["rgb_array"]


def _check_render_mode(render_mode: str | None) -> None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")


def _as_actions(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The action as a C-contiguous float32 array of `shape`, or a ValueError
    that names what is wrong (NaN and inf are named by the Rust env)."""
    a = np.asarray(action)
    if a.dtype.kind != "f":
        raise ValueError(f"action must be a float array, got dtype {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    # Aligned and C-contiguous, copied when it is not; the engine copies it
    # again before it releases the GIL.
    return np.require(a, dtype=np.float32, requirements=["C", "A"])


def _new_seed(np_random: np.random.Generator) -> int:
    return int(np_random.integers(0, 2**63 - 1))


def _seed(seed: Any, what: str = "seed") -> int | None:
    """A seed as Gymnasium means it: None, or a whole number (Python's or
    numpy's) in [0, 2**64). Anything else is refused by name, never cut or
    rounded into another seed."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{what} must be None or a whole number, got {seed!r}")
    seed = int(seed)
    if not 0 <= seed < 2**64:
        raise ValueError(f"{what} must be in [0, 2**64), got {seed}")
    return seed


_NOT_PICKLED = (
    "cannot be pickled or copied: its state (the flight mid-episode, the random "
    "streams) lives in Rust. Make a new one with the same arguments and reset it "
    "with the same seed: the same seed gives the same episode."
)


def _check_open(env: Any) -> None:
    if env._env is None:
        raise gymnasium.error.ClosedEnvironmentError(
            f"{type(env).__name__} is closed: make a new one"
        )


class CatRobotEnv(gymnasium.Env):
    """One robot, one release per episode. See the module doc for the arguments."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": CONTROL_HZ}

    def __init__(
        self,
        preset: str = "paper",
        action_mode: str = "normalized",
        reward: dict | None = None,
        landing: Any = None,
        render_mode: str | None = None,
    ):
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        self._env = _catrobot.Env(preset, action_mode, reward, **_landing_args(landing))
        obs_space, act_space = self._env.spaces()
        self.observation_space = _box(obs_space)
        self.action_space = _box(act_space)
        self._seeded = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        _check_open(self)
        seed = _seed(seed)
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset takes no options, got {sorted(options)}")
        if seed is None and not self._seeded:
            seed = _new_seed(self.np_random)
        self._seeded = True
        return self._env.reset(seed)

    def step(self, action):
        _check_open(self)
        if not self._seeded:
            raise gymnasium.error.ResetNeeded("step() before the first reset(): call reset() first")
        return self._env.step(_as_actions(action, self.action_space.shape))

    def render(self):
        """The robot now (``render_mode="rgb_array"``), else None."""
        _check_open(self)
        if self.render_mode == "rgb_array":
            return self._env.render()
        return None

    def close(self):
        """Free the engine; any later call but ``close`` raises ``ClosedEnvironmentError``."""
        self._env = None

    def __reduce_ex__(self, protocol):
        raise TypeError(f"CatRobotEnv {_NOT_PICKLED}")


class CatRobotVectorEnv(VectorEnv):
    """``num_envs`` robots stepped in parallel by the Rust ``VecEnv`` (a rayon
    pool of ``threads``, the GIL released), with same-step autoreset: when an
    episode ends, ``obs`` already holds the next episode's first observation
    and ``info["final_obs"]``, ``info["final_info"]`` the last one's.

    ``reset(seed=s)`` seeds env i with ``s + i``, as Gymnasium's own vector
    envs do, so env i equals a ``CatRobotEnv`` reset with seed ``s + i``.
    """

    metadata = {
        "render_modes": RENDER_MODES,
        "render_fps": CONTROL_HZ,
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }

    def __init__(
        self,
        num_envs: int,
        preset: str = "paper",
        action_mode: str = "normalized",
        reward: dict | None = None,
        landing: Any = None,
        render_mode: str | None = None,
        threads: int | None = None,
    ):
        _check_render_mode(render_mode)
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs must be an int, got {num_envs!r}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.render_mode = render_mode
        self.num_envs = int(num_envs)
        self._env = _catrobot.VecEnv(
            self.num_envs, preset, action_mode, reward, threads=threads, **_landing_args(landing)
        )
        obs_space, act_space = self._env.spaces()
        self.single_observation_space = _box(obs_space)
        self.single_action_space = _box(act_space)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = False

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        _check_open(self)
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds, got {len(seed)}")
            seed = [_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
            super().reset(seed=None)
        else:
            seed = _seed(seed)
            super().reset(seed=seed)
        if options:
            raise ValueError(f"reset takes no options, got {sorted(options)}")
        if seed is None and not self._seeded:
            seed = _new_seed(self.np_random)
        if isinstance(seed, int):
            if seed + self.num_envs > 2**64:
                raise ValueError(f"seed: env i takes seed + i, which passes 2**64 from {seed}")
            seed = [seed + i for i in range(self.num_envs)]
        if seed is not None and any(s is None for s in seed):
            seed = [_new_seed(self.np_random) if s is None else s for s in seed]
        self._seeded = True
        return self._env.reset(seed), {}

    def step(self, actions):
        _check_open(self)
        if not self._seeded:
            raise gymnasium.error.ResetNeeded("step() before the first reset(): call reset() first")
        actions = _as_actions(actions, self.action_space.shape)
        obs, rewards, terminated, truncated, ended, final_obs, final_infos = self._env.step(
            actions
        )
        infos: dict[str, Any] = {}
        for k, i in enumerate(ended):
            infos = self._add_info(infos, {"final_obs": final_obs[k], "final_info": final_infos[k]}, i)
        return obs, rewards, terminated, truncated, infos

    def render(self):
        """Every env's robot now (``render_mode="rgb_array"``), else None."""
        _check_open(self)
        if self.render_mode == "rgb_array":
            return tuple(self._env.render(i) for i in range(self.num_envs))
        return None

    def close(self, **kwargs):
        """Free the engine and its threads; any later call but ``close``
        raises ``ClosedEnvironmentError``."""
        self._env = None
        self.closed = True

    def __reduce_ex__(self, protocol):
        raise TypeError(f"CatRobotVectorEnv {_NOT_PICKLED}")
