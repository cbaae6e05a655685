"""Importing this module calls :func:`zoo_plugin.register`.

For the zoo's own scripts, which import ``--gym-packages`` modules before they build the experiment:
``python -m rl_zoo3.train --algo ppo_lstm --env sb3_core/PendulumNoVel-Shift-v0 --gym-packages zoo_plugin.auto``
reads this repository's ``hyperparams/ppo_lstm.yml``. (``--algo core`` needs ``sb3-core-zoo`` /
``python -m zoo_plugin``: the zoo checks ``--algo`` before it imports any package.)
"""

from zoo_plugin.registration import register

REGISTERED: list[str] = register()
