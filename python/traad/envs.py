"""traad's environments with Gymnasium's API and conventions, over the C++ core (traad._traad).

    env = traad.RingEnv()                       # FLOW's "stabilizing the ring"
    obs, info = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(np.array([0.5]))
    info["d_reward_d_action"], info["d_observation_d_action"]   # exact one-step gradients

    envs = traad.RingVectorEnv(num_envs=64, seed=1, threads=2)
    obs, info = envs.reset()                    # (64, 3)
    obs, rewards, terminated, truncated, info = envs.step(actions)   # actions: (64,)

Single environments: `reset(seed=None, options=None) -> (obs, info)`; without a seed the next
episode's seed is the previous one + 1 (the first is 0), so episodes are reproducible.
`step(action) -> (obs, reward, terminated, truncated, info)` with info holding the state after
the step ("position", "speed"), the applied command and the gate/cap flags, the fuel rates and
the exact gradients "d_reward_d_action", "d_observation_d_action", "d_position_d_action",
"d_speed_d_action" (∂s'/∂a). `render()` (render_mode "rgb_array") returns the episode so far as an
RGB space-time picture: time down, position across, each vehicle coloured by its speed.

Vector environments step B environments in one C++ call (traad::VectorEnv, threads owning
slices of environments) and auto-reset as Gymnasium < 1.0 does: an episode that ends in a step
is restarted in that step, its last observation is in info["final_observation"][b] with
info["_final_observation"][b] True, and its return and length in info["episode"]. The arrays
returned by `step` are read-only views of the C++ buffers: copy what you keep across steps.

The keyword options are the C++ EnvSettings (docs/environments.md): horizon, warmup_steps,
noise (σ, m/s²), gate (the paper's gate threshold, m/s²) and safe_speed (FLOW's safety layer).
When Gymnasium is importable the classes derive from gymnasium.Env / gymnasium.vector.VectorEnv
and use gymnasium.spaces.Box, and traad/__init__.py registers "traad/Ring-v0",
"traad/FigureEight-v0" and "traad/Lane-v0".
"""
import numpy as np

from . import _traad

try:  # Gymnasium is optional: not a Debian package
    import gymnasium as _gym
    from gymnasium.spaces import Box
    _EnvBase = _gym.Env
    _VectorBase = _gym.vector.VectorEnv
except ImportError:  # pragma: no cover - exercised where Gymnasium is absent
    _gym = None
    from .spaces import Box
    _EnvBase = object
    _VectorBase = object

_INFO_KEYS = ("position", "speed", "fuel", "time", "action", "applied_action", "expert_action", "gated", "capped",
              "collision", "d_reward_d_action", "d_observation_d_action", "d_position_d_action", "d_speed_d_action")


def _as_action(action):
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.size != 1:
        raise ValueError(f"action: expected one acceleration (shape () or (1,)), got shape {np.shape(action)}")
    return float(a[0])


def space_time_picture(positions, speeds, road_length, width=400, max_speed=None):
    """An RGB image (uint8, time × width × 3) of a trajectory: row k is step k, each vehicle a
    pixel at its position (modulo road_length; across the whole range for an open lane) coloured
    from red (standing) through yellow to green (max_speed and faster) on white."""
    positions = np.asarray(positions, dtype=np.float64)
    speeds = np.asarray(speeds, dtype=np.float64)
    steps = positions.shape[0]
    image = np.full((max(steps, 1), width, 3), 255, dtype=np.uint8)
    if steps == 0:
        return image
    if np.isfinite(road_length):
        column = np.mod(positions, road_length) / road_length
    else:
        lo, hi = positions.min(), positions.max()
        column = (positions - lo) / max(hi - lo, 1e-9)
    column = np.clip((column * (width - 1)).astype(int), 0, width - 1)
    top = max_speed if max_speed else max(float(speeds.max()), 1e-9)
    level = np.clip(speeds / top, 0.0, 1.0)
    red = np.where(level < 0.5, 255, (255 * 2 * (1 - level))).astype(np.uint8)
    green = np.where(level < 0.5, 255 * 2 * level, 255).astype(np.uint8)
    rows = np.repeat(np.arange(steps), positions.shape[1])
    image[rows, column.reshape(-1), 0] = red.reshape(-1)
    image[rows, column.reshape(-1), 1] = green.reshape(-1)
    image[rows, column.reshape(-1), 2] = 0
    return image


class _TraadEnv(_EnvBase):
    """A Gymnasium-style single environment over one C++ `<Name>Core` (see the module doc)."""

    _core_type = None
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode=None, **options):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r}: expected None or 'rgb_array'")
        self.render_mode = render_mode
        self._options = options
        self._core = self._core_type(**options)
        self.action_space = Box(self._core.action_low, self._core.action_high, (1,), np.float64)
        self.observation_space = Box(-np.inf, np.inf, (self._core.observation_size,), np.float64)
        self._next_seed = 0
        self._positions, self._speeds = [], []

    @property
    def core(self):
        """The C++ environment (traad._traad.<Name>Core)."""
        return self._core

    def reset(self, *, seed=None, options=None):
        if options:
            raise ValueError(f"reset: options {sorted(options)} are not supported (pass them to the constructor)")
        if seed is None:
            seed = self._next_seed
        self._next_seed = int(seed) + 1
        r = self._core.reset(int(seed))
        self._positions, self._speeds = [r["position"]], [r["speed"]]
        info = {key: r[key] for key in ("position", "speed", "time")}
        info["seed"] = int(seed)
        return r["observation"], info

    def step(self, action):
        r = self._core.step(_as_action(action))
        self._positions.append(r["position"])
        self._speeds.append(r["speed"])
        return r["observation"], r["reward"], r["terminated"], r["truncated"], {key: r[key] for key in _INFO_KEYS}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return space_time_picture(np.array(self._positions), np.array(self._speeds), self._core.road_length)

    def close(self):
        pass


_RING_REWARDS = {"wave_attenuation": "RingEnv", "desired_velocity": "RingDesiredVelocityEnv"}


def _ring_core(reward, suffix):
    if reward not in _RING_REWARDS:
        raise ValueError(f"reward = {reward!r}: expected one of {sorted(_RING_REWARDS)}")
    return getattr(_traad, _RING_REWARDS[reward] + suffix)


class RingEnv(_TraadEnv):
    """FLOW's "stabilizing the ring": 21 noisy IDM humans and one controlled vehicle, ring
    length drawn per episode in [220, 270] m, 750 warm-up steps, horizon 3000, a in [−1, 1].
    reward="wave_attenuation" (FLOW's, the default) or "desired_velocity" (FLOW's
    desired_velocity at each episode's ring equilibrium speed)."""

    def __init__(self, render_mode=None, reward="wave_attenuation", **options):
        self._core_type = _ring_core(reward, "Core")
        super().__init__(render_mode=render_mode, **options)


class FigureEightEnv(_TraadEnv):
    """FLOW's figure-eight: 13 noisy IDM humans and one controlled vehicle, horizon 1500,
    a in [−3, 3], desired_velocity reward (20 m/s)."""
    _core_type = _traad.FigureEightEnvCore


class LaneEnv(_TraadEnv):
    """An open lane behind a prescribed leader: 9 IDM humans and one controlled vehicle,
    horizon 1000, a in [−3, 3], the paper's combined reward."""
    _core_type = _traad.LaneEnvCore


class _TraadVectorEnv(_VectorBase):
    """B environments in lockstep over one C++ `<Name>VectorCore` (see the module doc)."""

    _core_type = None

    def __init__(self, num_envs, seed=0, threads=1, **options):
        self._options = options
        self._threads = int(threads)
        self.num_envs = int(num_envs)
        self._build(int(seed))
        self.single_action_space = Box(self._core.action_low, self._core.action_high, (1,), np.float64)
        self.single_observation_space = Box(-np.inf, np.inf, (self._core.observation_size,), np.float64)
        self.action_space = Box(self._core.action_low, self._core.action_high, (self.num_envs,), np.float64)
        self.observation_space = Box(-np.inf, np.inf, (self.num_envs, self._core.observation_size), np.float64)

    def _build(self, seed):
        self._core = core = self._core_type(self.num_envs, seed, self._threads, **self._options)
        # The C++ buffers never move: their views are made once and returned by every step.
        self._obs, self._rewards = core.observations, core.rewards
        self._terminated, self._truncated = core.terminated.view(np.bool_), core.truncated.view(np.bool_)
        self._info = {"d_reward_d_action": core.d_reward_d_action, "d_observation_d_action": core.d_observation_d_action,
                      "state_gradient_norm": core.state_gradient_norms}
        self._final = core.final_observations

    @property
    def core(self):
        """The C++ vector environment (traad._traad.<Name>VectorCore)."""
        return self._core

    def reset(self, *, seed=None, options=None):
        """Starts every environment's next episode; a seed rebuilds the vector from that seed
        (environment b's k-th episode then has seed derive_seed(derive_seed(seed, b), k))."""
        if options:
            raise ValueError(f"reset: options {sorted(options)} are not supported (pass them to the constructor)")
        if seed is not None:
            self._build(int(seed))
        self._core.reset()
        return self._obs, {}

    def step(self, actions):
        core = self._core
        core.step(np.reshape(actions, -1))  # the C++ side checks the size and the values
        terminated, truncated = self._terminated, self._truncated
        if not (terminated.any() or truncated.any()):
            return self._obs, self._rewards, terminated, truncated, dict(self._info)
        ended = terminated | truncated
        info = dict(self._info)
        info["final_observation"] = self._final
        info["_final_observation"] = ended
        returns = np.array([core.finished_return(b) if ended[b] else 0.0 for b in range(self.num_envs)])
        lengths = np.array([core.finished_length(b) if ended[b] else 0 for b in range(self.num_envs)])
        info["episode"] = {"r": returns, "l": lengths}
        info["_episode"] = ended
        return self._obs, self._rewards, terminated, truncated, info

    def close(self, **kwargs):
        pass


class RingVectorEnv(_TraadVectorEnv):
    """B copies of RingEnv stepped in lockstep (the same `reward` choice)."""

    def __init__(self, num_envs, seed=0, threads=1, reward="wave_attenuation", **options):
        self._core_type = _ring_core(reward, "VectorCore")
        super().__init__(num_envs, seed=seed, threads=threads, **options)


class FigureEightVectorEnv(_TraadVectorEnv):
    """B copies of FigureEightEnv stepped in lockstep."""
    _core_type = _traad.FigureEightEnvVectorCore


class LaneVectorEnv(_TraadVectorEnv):
    """B copies of LaneEnv stepped in lockstep."""
    _core_type = _traad.LaneEnvVectorCore
