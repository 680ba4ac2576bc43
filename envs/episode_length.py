"""The episode length the time limit imposes, told to the env (``gym.make(..., max_episode_steps=N)``).

Gymnasium keeps ``max_episode_steps`` in the :class:`~gymnasium.wrappers.TimeLimit` wrapper: the
env itself gets a spec whose ``max_episode_steps`` is None, so it cannot know N. Every id is registered
with this wrapper outside the time limit; it reads N from the wrapped spec (the registered value, or
the one ``gym.make`` was given; None when ``max_episode_steps=-1`` removes the limit) and passes it to
``env.unwrapped.set_episode_steps``, which the time-fraction observation, Reach's path period and the
divergence penalty read.
"""

from __future__ import annotations

import gymnasium as gym


class EpisodeLength(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Sets ``env.unwrapped``'s episode length to the wrapped env's ``spec.max_episode_steps`` (see module)."""

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        spec = env.spec
        self.unwrapped.set_episode_steps(None if spec is None else spec.max_episode_steps)
