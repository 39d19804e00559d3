"""A gym-style DMC environment over PyPI dm_control, standing in for the reference repositories'
vendored dmc2gym and dm_control copies (which no longer install). It does what dmc2gym does for
state observations, as pbrl's tasks do (README, "Tasks"):

- the observation dict flattened in its key order, as float32;
- actions in [-1, 1] mapped affinely to each actuator's range (dmc2gym `_convert_action`);
- frame skip 1; the episode ends after 1000 steps (dmc2gym's TimeLimit);
- `task_kwargs={"random": seed}` seeds the task; `action_space.sample()` has its own stream.

Measurement glue for benches/reference, not part of pbrl.
"""

import numpy as np
from dm_control import suite


class Box:
    """The parts of gym.spaces.Box the reference code uses: shape, low, high, sample, seed."""

    def __init__(self, low, high, shape, dtype=np.float32, seed=None):
        self.shape = tuple(shape)
        self.dtype = np.dtype(dtype)
        self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), self.shape).copy()
        self.seed(seed)

    def seed(self, seed=None):
        self._rng = np.random.RandomState(seed)
        return [seed]

    def sample(self):
        return self._rng.uniform(self.low, self.high).astype(self.dtype)

    def contains(self, x):
        x = np.asarray(x)
        return x.shape == self.shape and bool(np.all(x >= self.low) and np.all(x <= self.high))


class DMCEnv:
    def __init__(self, domain_name, task_name, seed, episode_length=1000):
        self._env = suite.load(domain_name, task_name, task_kwargs={"random": seed})
        spec = self._env.action_spec()
        self._true_low = spec.minimum.astype(np.float64)
        self._true_high = spec.maximum.astype(np.float64)
        self.action_space = Box(-1.0, 1.0, spec.shape, np.float32, seed)
        obs_dim = sum(int(np.prod(v.shape)) for v in self._env.observation_spec().values())
        self.observation_space = Box(-np.inf, np.inf, (obs_dim,), np.float32, seed)
        self._max_episode_steps = episode_length
        self._t = 0

    def seed(self, seed=None):
        self.action_space.seed(seed)
        self.observation_space.seed(seed)

    @staticmethod
    def _flatten(observation):
        pieces = [np.asarray(v, dtype=np.float64).ravel() for v in observation.values()]
        return np.concatenate(pieces).astype(np.float32)

    def reset(self):
        self._t = 0
        return self._flatten(self._env.reset().observation)

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        assert a.shape == self.action_space.shape and np.all(np.abs(a) <= 1.0 + 1e-6), a
        a = self._true_low + (a + 1.0) / 2.0 * (self._true_high - self._true_low)
        ts = self._env.step(a)
        self._t += 1
        done = ts.last() or self._t >= self._max_episode_steps
        return self._flatten(ts.observation), float(ts.reward or 0.0), done, {"discount": ts.discount}

    def render(self, *args, **kwargs):
        raise NotImplementedError("state-based measurements only")


def make(domain_name, task_name, seed=1, visualize_reward=True, **kwargs):
    return DMCEnv(domain_name, task_name, seed)
