"""The deep-RL mode: the Gymnasium environment's steps per second alone, and a training's, per
algorithm with its tuned settings, on one environment and on two environment processes (the training
study's own measurement, ``python -m experiments.rl_training --throughput``, run as a command)."""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from .noise import env_speed


def run_rl(repeat: int = 3) -> dict:
    """{'env': env_speed(...), 'training': {algo: {n_envs: {steps_per_s, wall_s, transitions}}}}."""
    env = env_speed(repeat=repeat)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "experiments.rl_training", "--throughput", "--algo", "sac,td3,ppo,dqn",
               "--n-envs", "2", "--store", str(Path(tmp) / "store")]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    from experiments.core.paths import DATA
    training = json.loads((DATA / "rl_training" / "throughput.json").read_text())["results"]
    return {"env": env, "training": training}


__all__ = ["run_rl"]
