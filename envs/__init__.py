"""Gymnasium environments over the nozzlepath planner; importing this package registers them.

* ``nozzlepath/StepLength-v0``: choose each NL-line's length from a ladder of fractions of lambda_max.
* ``nozzlepath/StepLengthContinuous-v0``: the same with a continuous action in [-1, 1].

Gymnasium 1.x loads no plugin entry points, so ``import envs`` before ``gymnasium.make``.
"""

import gymnasium

from .surfaces import FEATURE_KINDS, SurfaceSpec, random_heights, random_surface

MAX_EPISODE_STEPS = 2000

ENV_IDS = ("nozzlepath/StepLength-v0", "nozzlepath/StepLengthContinuous-v0")

for env_id, continuous in zip(ENV_IDS, (False, True), strict=True):
    if env_id not in gymnasium.registry:
        gymnasium.register(
            id=env_id,
            entry_point="envs.step_length:StepLengthEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs={"continuous": continuous},
        )
del env_id, continuous

__all__ = ["ENV_IDS", "FEATURE_KINDS", "MAX_EPISODE_STEPS", "SurfaceSpec", "random_heights", "random_surface"]
