"""The policy interface shared by every method, and saving / loading trained Q-policies.

A saved policy is a directory holding ``q_network.pt`` (the online network's ``state_dict``)
and ``manifest.json`` (how to rebuild the network plus whatever provenance the caller adds:
observation spec, training command, seed, episodes, wall time, package version, final success).
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch

from agents.checkpoint import atomic_write_bytes, atomic_write_text
from agents.dqn import DQNAgent
from agents.networks import build_q_network

MANIFEST = "manifest.json"
WEIGHTS = "q_network.pt"
FORMAT = "agents.policy/1"


@runtime_checkable
class QFunction(Protocol):
    """Anything that scores the discrete actions of one flat observation."""

    def q_values(self, obs: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class Policy(Protocol):
    """What every policy implements: act on one observation; reset between episodes."""

    def act(self, observation: Any) -> int: ...

    def reset(self) -> None: ...


def _flat(observation: Any) -> np.ndarray:
    return np.asarray(observation, dtype=np.float32)


class GreedyQPolicy:
    """Act greedily (ties to the lowest action) on ``q_function(view(observation))``."""

    def __init__(self, q_function: QFunction, view: Callable[[Any], np.ndarray] = _flat) -> None:
        self.q_function = q_function
        self.view = view

    def act(self, observation: Any) -> int:
        return int(np.argmax(self.q_function.q_values(self.view(observation))))

    def reset(self) -> None:
        """Stateless: nothing to reset."""


class PolicyLoadError(ValueError):
    """A saved policy directory is incomplete, damaged, or not the policy that was expected."""

    def __init__(self, directory: str | os.PathLike[str], problem: str) -> None:
        super().__init__(f"policy {os.fspath(directory)}: {problem}")
        self.directory = Path(directory)


class SavedQFunction:
    """A Q-network rebuilt from a policy directory; ``manifest`` is its parsed manifest.json."""

    def __init__(self, network: torch.nn.Module, manifest: dict[str, Any]) -> None:
        self.network = network.eval()
        self.manifest = manifest

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.network(torch.as_tensor(np.asarray(obs, dtype=np.float32))).numpy()

    @property
    def n_actions(self) -> int:
        """Number of actions (Q values per observation)."""
        return int(self.manifest["n_actions"])

    def act(self, obs: np.ndarray, explore: bool = False) -> int:
        """Greedy action, so a saved network can stand in for a frozen ``DQNAgent``."""
        if explore:
            raise ValueError("a saved Q-function is frozen: it cannot explore")
        return int(np.argmax(self.q_values(obs)))


def save_policy(
    directory: str | os.PathLike[str], agent: DQNAgent, manifest: Mapping[str, Any]
) -> None:
    """Write the agent's online network and a manifest (caller's fields + the agent's own).

    The agent's facts (sizes, architecture, hyper-parameters) are authoritative: a caller field
    that contradicts one raises ``ValueError`` instead of writing a misleading manifest.
    """
    own = {
        "format": FORMAT,
        "weights": WEIGHTS,
        "obs_dim": agent.obs_dim,
        "n_actions": agent.n_actions,
        "hidden_sizes": list(agent.config.hidden_sizes),
        "dueling": agent.config.dueling,
        "hyperparameters": asdict(agent.config),
        "env_steps": agent.counters.env_steps,
        "gradient_updates": agent.counters.updates,
        "torch_version": torch.__version__,
    }
    own = json.loads(json.dumps(own))  # tuples -> lists, so the comparison below is like for like
    for key, value in manifest.items():
        if key in own and own[key] != value:
            raise ValueError(f"manifest {key!r}={value!r} contradicts the agent ({own[key]!r})")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    torch.save(agent.online.state_dict(), buffer)
    atomic_write_bytes(directory / WEIGHTS, buffer.getvalue())
    text = json.dumps({**manifest, **own}, indent=2, sort_keys=True) + "\n"
    atomic_write_text(directory / MANIFEST, text)


def load_q_function(
    directory: str | os.PathLike[str],
    expected_obs_dim: int | None = None,
    expected_n_actions: int | None = None,
) -> SavedQFunction:
    """Rebuild a saved Q-network, checking its manifest against the expected sizes."""
    directory = Path(directory)
    try:
        manifest = json.loads((directory / MANIFEST).read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise PolicyLoadError(directory, f"no {MANIFEST}") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PolicyLoadError(directory, f"{MANIFEST} is not valid JSON ({exc})") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise PolicyLoadError(directory, f"{MANIFEST} is not an {FORMAT} manifest")
    for key, expected in (("obs_dim", expected_obs_dim), ("n_actions", expected_n_actions)):
        if expected is not None and manifest[key] != expected:
            raise PolicyLoadError(
                directory, f"{key} mismatch: saved policy has {manifest[key]}, expected {expected}"
            )
    network = build_q_network(
        manifest["obs_dim"], manifest["n_actions"], manifest["hidden_sizes"], manifest["dueling"]
    )
    try:
        weights = torch.load(directory / WEIGHTS, map_location="cpu", weights_only=True)
        network.load_state_dict(weights)
    except FileNotFoundError as exc:
        raise PolicyLoadError(directory, f"no {WEIGHTS}") from exc
    except Exception as exc:  # damaged file or weights that do not fit the manifest
        raise PolicyLoadError(
            directory, f"{WEIGHTS} cannot be loaded ({type(exc).__name__}: {exc})"
        ) from exc
    return SavedQFunction(network, manifest)


def load_policy(
    directory: str | os.PathLike[str],
    expected_obs_dim: int | None = None,
    expected_n_actions: int | None = None,
    view: Callable[[Any], np.ndarray] = _flat,
) -> GreedyQPolicy:
    """A greedy policy over a saved Q-network; its manifest is ``policy.q_function.manifest``."""
    return GreedyQPolicy(load_q_function(directory, expected_obs_dim, expected_n_actions), view)
