"""Gymnasium environments over the nozzlepath planner; importing this package registers them.

* ``nozzlepath/StepLength-v0``: choose each NL-line's length from a ladder of fractions of lambda_max.
* ``nozzlepath/StepLengthContinuous-v0``: the same with a continuous action in [-1, 1].
* ``nozzlepath/FallLineTop-v0``: choose each step along the fall-line planner's streamlines, rewarded by the
  simulated top's RMS and the motion model's time (``envs.fall_line_top``).
* ``nozzlepath/FallLineTopContinuous-v0``: the same with a continuous action in [-1, 1].

Gymnasium 1.x loads no plugin entry points, so ``import envs`` before ``gymnasium.make``.
"""

import gymnasium

from .surfaces import FEATURE_KINDS, SurfaceSpec, random_heights, random_surface

MAX_EPISODE_STEPS = 2000
FALL_LINE_MAX_EPISODE_STEPS = 4000

ENV_IDS = ("nozzlepath/StepLength-v0", "nozzlepath/StepLengthContinuous-v0")
FALL_LINE_IDS = ("nozzlepath/FallLineTop-v0", "nozzlepath/FallLineTopContinuous-v0")

_ENTRIES = ((ENV_IDS, "envs.step_length:StepLengthEnv", MAX_EPISODE_STEPS),
            (FALL_LINE_IDS, "envs.fall_line_top:FallLineTopEnv", FALL_LINE_MAX_EPISODE_STEPS))
for ids, entry_point, max_steps in _ENTRIES:
    for env_id, continuous in zip(ids, (False, True), strict=True):
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps,
                               kwargs={"continuous": continuous})
del ids, entry_point, max_steps, env_id, continuous

__all__ = ["ENV_IDS", "FALL_LINE_IDS", "FALL_LINE_MAX_EPISODE_STEPS", "FEATURE_KINDS", "MAX_EPISODE_STEPS",
           "SurfaceSpec", "random_heights", "random_surface"]
