"""The twin as Gymnasium environments, registered on import: ``gymnasium.make("purcell_twin.envs:PurcellSwimmer-v0")``
and ``gymnasium.make("purcell_twin.envs:PurcellPathFollow-v0")`` (docs/design.md §11)."""

from __future__ import annotations

import gymnasium as gym

ENVIRONMENTS = {
    "PurcellSwimmer-v0": "purcell_twin.envs.swimmer:PurcellSwimmerEnv",
    "PurcellPathFollow-v0": "purcell_twin.envs.path_follow:PurcellPathFollowEnv",
}

for _id, _entry in ENVIRONMENTS.items():
    if _id not in gym.registry:  # a reload of this module registers nothing twice
        gym.register(id=_id, entry_point=_entry)  # the episode's time limit is the environment's own (episode_s)
