"""Training a Stable-Baselines3 agent in the Gymnasium environment of a study preset (the extra ``rl``).

    python -m experiments.rl_training --algo sac --days 730 --seeds 3

Each (algorithm, seed) is one training, stored under the hash of all its settings in
``reports/data/rl_training/store/``: checkpoints while it runs (so an interrupted training resumes
where its last checkpoint left it, with the same numbers as an uninterrupted one), then the trained
policy (``policy.pt`` and its sidecar, which ``make("sb3", path=...)`` loads) and its learning curve.
The trained policies are then evaluated, frozen, on the preset's own study seeds (which no training
episode uses) beside the operator and the constant 1.20 g/m3, through the study runner and the ITPI
family's store (the operator's runs of the main job are reused).
"""
