"""A trained policy as files and as a controller: ``save_policy`` writes the weights (a torch state dict,
read back as tensors only) and a JSON sidecar (the algorithm, the observation interface and
normalisation it was trained with, its hidden layers, the weights' hash); ``SB3Policy``
(``make("sb3", path="policy.pt", deterministic=True)``) rebuilds the frozen policy from them, never
unpickling anything from a file (the weights of a Stable-Baselines3 zip are read the same way).
"""
from __future__ import annotations

import hashlib
import io
import json
import pickle
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plant.infrastructure.files import atomic_write, atomic_write_text
from plant.instrumentation.operation import Operation
from plant.simulation.contract import Observation

from .rl_interface import Interface
from .sb3 import OFF_POLICY, quiet_logger, sb3_modules, spaces_env

SIDECAR_SUFFIX = ".json"


POLICY_FORMAT = 1
"""The version of the policy file and its sidecar that ``save_policy`` writes."""


POLICY_CLASSES = ("dqn", "sac", "td3", "ppo", "a2c")
"""The algorithms whose policies ``SB3Policy`` rebuilds from a sidecar."""
ACTION_KINDS_OF = {"dqn": ("discrete",), "sac": ("box",), "td3": ("box",)}
"""The action spaces an algorithm's policy acts on (the others take either)."""


def save_policy(model, path, algo: str, interface: Interface, obs_scales, *, net_arch, **extra) -> Path:
    """Write the policy network's weights of ``model`` at ``path`` (a torch file of tensors only, which
    ``torch.load(weights_only=True)`` reads without running code) and the sidecar ``<path>.json`` that
    ``SB3Policy`` rebuilds the policy from: the format, the algorithm, the interface's options, the
    observation scales [g/m3], the hidden layers ``net_arch``, ``extra`` (plain data) and the weights
    file's SHA-256. Both writes are atomic; the same weights give the same bytes."""
    _, torch = sb3_modules()
    path = Path(path)
    buffer = io.BytesIO()
    torch.save({k: v.detach().cpu() for k, v in model.policy.state_dict().items()}, buffer)
    data = buffer.getvalue()
    atomic_write(path, lambda tmp: tmp.write_bytes(data))
    sidecar = {"format": POLICY_FORMAT, "algo": algo, "interface": interface.options(), "obs_scales": list(obs_scales),
               "net_arch": [int(n) for n in net_arch], **extra, "sha256": hashlib.sha256(data).hexdigest()}
    atomic_write_text(Path(str(path) + SIDECAR_SUFFIX), json.dumps(sidecar, indent=1))
    return path


def read_weights(path) -> dict:
    """The policy network's weights {name: tensor} of a policy file, read without running any code from
    it: ``save_policy``'s torch file, or a Stable-Baselines3 zip, of which only ``policy.pth`` (its weights,
    the same kind of file) is read, never the pickled Python objects of its ``data`` entry. Both through
    ``torch.load(weights_only=True)``, which refuses anything but tensors and plain containers. An
    unreadable file is a one-line ValueError naming it."""
    _, torch = sb3_modules()
    path = Path(path)
    try:
        raw = path.read_bytes()
        if zipfile.is_zipfile(io.BytesIO(raw)):
            with zipfile.ZipFile(io.BytesIO(raw)) as zf:
                if "policy.pth" in zf.namelist():  # a Stable-Baselines3 zip: its weights entry only
                    raw = zf.read("policy.pth")
        with warnings.catch_warnings():  # torch's note on the pickle protocol of a file it then refuses
            warnings.simplefilter("ignore", UserWarning)
            weights = torch.load(io.BytesIO(raw), weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as exc:  # torch's weights-only loader refused a Python object
        detail = str(exc).split("WeightsUnpickler error:", 1)[-1].split("Check the documentation", 1)[0]
        detail = " ".join(detail.split())[:200]
        raise ValueError(f"sb3: {path} is not a readable policy file: torch's weights-only loader, which takes tensors "
                         f"alone, refused it ({detail}); it is never loaded another way, since unpickling a file runs "
                         "its code") from None
    except Exception as exc:  # zipfile, a truncated file, OSError
        raise ValueError(f"sb3: {path} is not a readable policy file (expected the policy's weights as tensors; "
                         f"{type(exc).__name__}: {str(exc).splitlines()[0][:160]})") from None
    if not (isinstance(weights, dict) and weights and all(isinstance(v, torch.Tensor) for v in weights.values())):
        raise ValueError(f"sb3: {path} holds no policy weights (expected a dict of tensors)")
    return weights


def read_sidecar(path) -> dict:
    """The sidecar ``<path>.json`` of a policy file (plain JSON), checked: a one-line ValueError naming the
    file and what is expected where it is missing, not JSON, or lacks a field."""
    side = Path(str(path) + SIDECAR_SUFFIX)
    if not side.is_file():
        raise ValueError(f"sb3: {side} is missing: the sidecar with the policy's algorithm, interface, obs_scales "
                         "and net_arch (save_policy writes it)")
    try:
        doc = json.loads(side.read_text())
        missing = [k for k in ("algo", "obs_scales", "interface", "net_arch", "sha256") if k not in doc]
    except (OSError, ValueError, TypeError) as exc:
        raise ValueError(f"sb3: {side} is not a policy sidecar (expected JSON with algo, obs_scales, interface, "
                         f"net_arch, sha256): {exc}") from None
    if missing:
        raise ValueError(f"sb3: {side} is not a policy sidecar: it lacks {', '.join(missing)} (a policy from "
                         "elsewhere: export its weights with save_policy, whose sidecar names them)")
    if doc["algo"] not in POLICY_CLASSES:
        raise ValueError(f"sb3: {side}: algo {doc['algo']!r} is not one of {', '.join(POLICY_CLASSES)}")
    try:
        scales = np.asarray(doc["obs_scales"], float)
    except (TypeError, ValueError):
        scales = np.array([np.nan])
    if scales.ndim != 1 or not scales.size or not (np.all(np.isfinite(scales)) and np.all(scales > 0)):
        raise ValueError(f"sb3: {side}: obs_scales {doc['obs_scales']!r} must be finite numbers > 0 (the observation "
                         "is divided by them)")
    kind = doc["interface"].get("action_space", "discrete") if isinstance(doc["interface"], dict) else None
    kinds = ACTION_KINDS_OF.get(doc["algo"], ("discrete", "box"))
    if kind not in kinds:
        raise ValueError(f"sb3: {side}: algo {doc['algo']!r} acts on a {' or '.join(kinds)} action space, but its "
                         f"interface's is {kind!r}: the sidecar does not describe this policy")
    return doc


def policy_model(algo: str, interface: Interface, net_arch):
    """An untrained Stable-Baselines3 model of ``algo`` with ``interface``'s spaces and hidden layers
    ``net_arch``: the networks a sidecar's weights are loaded into."""
    sb3, torch = sb3_modules()
    torch.set_num_threads(1)
    classes = {"dqn": sb3.DQN, "sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO, "a2c": sb3.A2C}
    kwargs = {"buffer_size": 1} if algo in OFF_POLICY else {}
    model = classes[algo]("MlpPolicy", spaces_env(interface), policy_kwargs={"net_arch": list(net_arch)},
                          device="cpu", verbose=0, seed=0, **kwargs)
    model.set_logger(quiet_logger())
    return model


@dataclass(frozen=True)
class SB3PolicySettings:
    """A trained policy (``save_policy``'s file, or a Stable-Baselines3 zip's weights) as a controller.
    Nothing of the file runs: its weights are read as tensors and the policy rebuilt from the sidecar.

    Attributes:
        path: The policy file with its sidecar ``<path>.json`` (algorithm, interface, obs_scales, net_arch).
        deterministic: Act on the policy's mean or greedy action (False: sample it, seeded).
        sha256: The policy file's SHA-256 (filled from the file when empty, so a stored run's key changes
            when the file does; a given one that differs is refused, and so is a file whose sidecar
            records another).
        sidecar_sha256: The sidecar's SHA-256 (filled from it when empty: its obs_scales and interface
            shape the numbers, so they are in the key).
    """

    path: str = ""
    deterministic: bool = True
    sha256: str = ""
    sidecar_sha256: str = ""

    def __post_init__(self):
        p = Path(self.path)
        if not self.path or not p.is_file():
            raise ValueError(f"sb3: path {self.path!r} is not a policy file")
        doc = read_sidecar(p)
        digest = hashlib.sha256(p.read_bytes()).hexdigest()
        if doc["sha256"] != digest:
            raise ValueError(f"sb3: {p} has SHA-256 {digest[:16]}..., not the {str(doc['sha256'])[:16]}... its sidecar "
                             "records: the file was replaced or edited after it was saved; refused")
        if self.sha256 and self.sha256 != digest:
            raise ValueError(f"sb3: {p} has SHA-256 {digest[:16]}..., not the given {self.sha256[:16]}...: the file "
                             "changed since these settings were made")
        side = hashlib.sha256(Path(str(p) + SIDECAR_SUFFIX).read_bytes()).hexdigest()
        if self.sidecar_sha256 and self.sidecar_sha256 != side:
            raise ValueError(f"sb3: {p}{SIDECAR_SUFFIX} changed since these settings were made (SHA-256 "
                             f"{side[:16]}..., not {self.sidecar_sha256[:16]}...)")
        object.__setattr__(self, "sha256", digest)
        object.__setattr__(self, "sidecar_sha256", side)

    @property
    def handles(self) -> tuple:
        """What the policy sets: its sidecar's interface handles (('DO5',) where it names none), so a study
        instruments the DO loops of the tanks it acts on (``ControllerSpec.do_tanks``)."""
        return tuple(read_sidecar(self.path)["interface"].get("handles") or ("DO5",))


class SB3Policy:
    """A trained policy, frozen, as a controller (see the module docstring): rebuilt from its sidecar, its
    weights loaded as tensors (``read_weights``)."""

    def __init__(self, settings: SB3PolicySettings):
        sb3_modules()
        self.settings = settings
        side = read_sidecar(settings.path)
        algo = side["algo"]
        try:
            self.interface = Interface(owner="sb3", **side["interface"])
            self.scales = np.asarray(side["obs_scales"], float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"sb3: {settings.path}{SIDECAR_SUFFIX}: its interface or obs_scales are invalid: "
                             f"{exc}") from None
        if self.scales.shape != (len(self.interface.observation_names),):
            raise ValueError(f"sb3: {settings.path}{SIDECAR_SUFFIX}: obs_scales {side['obs_scales']} do not match the "
                             f"observation {list(self.interface.observation_names)}")
        self.handles = self.interface.handles
        self.model = policy_model(algo, self.interface, side["net_arch"])
        weights = read_weights(settings.path)
        try:
            self.model.policy.load_state_dict(weights)
        except RuntimeError as exc:
            raise ValueError(f"sb3: {settings.path}: its weights do not fit a {algo.upper()} policy of net_arch "
                             f"{side['net_arch']} on {len(self.interface.signals)} signals (does the sidecar belong "
                             f"to this file?): {str(exc).splitlines()[0][:160]}") from None
        self.model.policy.set_training_mode(False)
        self.name = f"{algo.upper()} policy {Path(settings.path).stem}"

    def reset(self, *, seed: int | None = None) -> None:
        _, torch = sb3_modules()
        torch.manual_seed(0 if seed is None else int(seed))

    def act(self, obs: Observation) -> tuple[Operation, dict]:
        x = (self.interface.observe(obs) / self.scales).astype(np.float32)
        a, _ = self.model.predict(x, deterministic=self.settings.deterministic)
        a = int(a) if self.interface.kind == "discrete" else np.asarray(a, float).reshape(-1)
        return self.interface.decide(a)


__all__ = ["SB3Policy", "SB3PolicySettings", "save_policy", "read_weights", "read_sidecar", "policy_model",
           "POLICY_FORMAT", "POLICY_CLASSES", "SIDECAR_SUFFIX"]
