"""Saving and loading trained Q-policies (the policy interface is `agents.policy`).

A saved policy is a directory holding ``q_network.pt`` (the online network's ``state_dict``)
and ``manifest.json`` (how to rebuild the network plus whatever provenance the caller adds:
observation spec, training command, seed, episodes, wall time, package version, final success).

Loading verifies before it builds anything: both files are regular files, not links (read by
`agents.files.read_bytes`), of at most `MAX_MANIFEST_BYTES` and `MAX_WEIGHTS_BYTES`; the
manifest's fields have the right types and sizes; the weights archive expands to at most
`MAX_WEIGHTS_BYTES` (a compressed zip bomb is refused unread); ``q_network.pt`` has the SHA-256
digest the manifest records (``weights_sha256``: a flipped bit or a swapped file is refused,
not evaluated); the network those sizes describe fits in a file that large; and the weights
load with ``weights_only=True`` into exactly that network. Every failure is a
`PolicyLoadError` naming the directory and the problem.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import zipfile
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.checkpoint import describe_load_error
from agents.dqn import DQNAgent
from agents.files import atomic_write_bytes, atomic_write_text, read_bytes
from agents.networks import build_q_network, q_values
from agents.policy import GreedyQPolicy, View

MANIFEST = "manifest.json"
WEIGHTS = "q_network.pt"
FORMAT = "agents.policy/1"
DIGEST = "weights_sha256"
"""Manifest field holding the SHA-256 of the weights file."""
MAX_MANIFEST_BYTES = 2**20
"""The largest manifest.json loaded (a shipped one is a few kB)."""
MAX_WEIGHTS_BYTES = 256 * 2**20
"""The largest q_network.pt loaded, and the most its archive may expand to (64M float32
parameters; the shipped networks are tens of kB)."""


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
        """Q values of one observation (D,) or a batch (E, D) (`agents.networks.q_values`)."""
        return q_values(self.network, obs)

    @property
    def n_actions(self) -> int:
        """Number of actions (Q values per observation)."""
        return int(self.manifest["n_actions"])

    def act(self, obs: np.ndarray, explore: bool = False) -> int:
        """Greedy action, so a saved network can stand in for a frozen ``DQNAgent``."""
        if explore:
            raise ValueError("a saved Q-function is frozen: it cannot explore")
        return int(np.argmax(self.q_values(obs)))


def policy_manifest(agent: DQNAgent, manifest: Mapping[str, Any]) -> dict[str, Any]:
    """The caller's manifest fields plus the agent's own (sizes, architecture, counters).

    The agent's facts are authoritative: a caller field that contradicts one raises
    ``ValueError`` instead of writing a misleading manifest.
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
    return {**manifest, **own}


def write_policy(
    directory: str | os.PathLike[str], weights: Mapping[str, torch.Tensor],
    manifest: Mapping[str, Any],
) -> None:
    """Write ``weights`` (a network's ``state_dict``) and ``manifest`` with the weights' digest.

    ``manifest`` comes from `policy_manifest`. The two files are replaced one after the other;
    a reader in between sees a digest mismatch and refuses the pair rather than mixing them.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    torch.save(weights, buffer)
    data = buffer.getvalue()
    atomic_write_bytes(directory / WEIGHTS, data)
    text = json.dumps({**manifest, DIGEST: sha256(data)}, indent=2, sort_keys=True) + "\n"
    atomic_write_text(directory / MANIFEST, text)


def save_policy(
    directory: str | os.PathLike[str], agent: DQNAgent, manifest: Mapping[str, Any]
) -> None:
    """Write the agent's online network and a manifest (caller's fields + the agent's own)."""
    weights = agent.online.state_dict()
    for name, tensor in weights.items():
        # The network's parameters are views of its group's stacked rows: a copy of each
        # saves just its own numbers, not the storage it is a view of.
        weights[name] = tensor.clone()
    write_policy(directory, weights, policy_manifest(agent, manifest))


def sha256(data: bytes) -> str:
    """Hex SHA-256 digest of ``data``."""
    return hashlib.sha256(data).hexdigest()


def load_q_function(
    directory: str | os.PathLike[str],
    expected_obs_dim: int | None = None,
    expected_n_actions: int | None = None,
) -> SavedQFunction:
    """Rebuild a saved Q-network, checking its manifest, its digest and the expected sizes."""
    directory = Path(directory)
    manifest = _read_manifest(directory)
    for key, expected in (("obs_dim", expected_obs_dim), ("n_actions", expected_n_actions)):
        if expected is not None and manifest[key] != expected:
            raise PolicyLoadError(
                directory, f"{key} mismatch: saved policy has {manifest[key]}, expected {expected}"
            )
    data = _verified_weights(directory, manifest)
    network = build_q_network(
        manifest["obs_dim"], manifest["n_actions"], manifest["hidden_sizes"], manifest["dueling"]
    )
    try:
        weights = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for damaged files; report them all alike
        raise PolicyLoadError(directory, f"{WEIGHTS} {describe_load_error(exc)}") from exc
    try:
        network.load_state_dict(weights)
    except Exception as exc:  # weights that do not fit the network the manifest describes
        problem = "; ".join(line.strip() for line in str(exc).splitlines()[1:] if line.strip())
        raise PolicyLoadError(
            directory, f"{WEIGHTS} does not fit the manifest's network ({problem})"
        ) from exc
    return SavedQFunction(network, manifest)


def _read_manifest(directory: Path) -> dict[str, Any]:
    """The parsed, type-checked manifest.json of ``directory``."""
    data = _read(directory, MANIFEST, MAX_MANIFEST_BYTES)
    try:
        manifest = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, UnicodeDecodeError
        reason = "it nests too deeply" if isinstance(exc, RecursionError) else str(exc)
        raise PolicyLoadError(directory, f"{MANIFEST} is not valid JSON ({reason})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise PolicyLoadError(directory, f"{MANIFEST} is not an {FORMAT} manifest")
    problems = [f"{key} {problem}" for key, check in _FIELDS.items()
                if (problem := check(manifest.get(key, _MISSING)))]
    if problems:
        raise PolicyLoadError(directory, f"{MANIFEST} is invalid: {'; '.join(problems)}")
    if manifest["dueling"] and not manifest["hidden_sizes"]:
        raise PolicyLoadError(directory, f"{MANIFEST} is invalid: a dueling network needs "
                                         "hidden_sizes")
    return manifest


def _read(directory: Path, name: str, limit: int) -> bytes:
    """The bytes of ``directory/name`` (`read_bytes`: a regular file of at most ``limit``)."""
    try:
        return read_bytes(directory / name, limit)
    except FileNotFoundError as exc:
        raise PolicyLoadError(directory, f"no {name}") from exc
    except ValueError as exc:
        raise PolicyLoadError(directory, str(exc)) from None
    except OSError as exc:
        raise PolicyLoadError(directory, f"cannot read {name} ({exc.strerror})") from exc


def _expanded_size(directory: Path, data: bytes) -> int:
    """What the weights expand to when loaded: their zip members' sizes (torch saves a zip),
    or the file's own size (the legacy format is not compressed)."""
    if not zipfile.is_zipfile(io.BytesIO(data)):
        return len(data)
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            return sum(member.file_size for member in archive.infolist())
    except (zipfile.BadZipFile, ValueError) as exc:
        raise PolicyLoadError(directory, f"{WEIGHTS} is a damaged zip archive ({exc})") from None


def _verified_weights(directory: Path, manifest: dict[str, Any]) -> bytes:
    """The bytes of q_network.pt, if they expand to at most `MAX_WEIGHTS_BYTES`, have the
    manifest's digest and fit its network."""
    data = _read(directory, WEIGHTS, MAX_WEIGHTS_BYTES)
    expanded = _expanded_size(directory, data)
    if expanded > MAX_WEIGHTS_BYTES:
        raise PolicyLoadError(
            directory, f"{WEIGHTS} expands to {expanded} bytes, more than the "
                       f"{MAX_WEIGHTS_BYTES} accepted (MAX_WEIGHTS_BYTES): refused unread")
    if sha256(data) != manifest[DIGEST]:
        raise PolicyLoadError(
            directory, f"{WEIGHTS} is damaged or was replaced: its SHA-256 is {sha256(data)}, "
                       f"the manifest records {manifest[DIGEST]}"
        )
    sizes = [manifest["obs_dim"], *manifest["hidden_sizes"], manifest["n_actions"]]
    parameters = sum((n_in + 1) * n_out for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True))
    if 4 * parameters > len(data):  # float32: the file holds at least every layer's parameters
        raise PolicyLoadError(
            directory, f"the manifest's sizes {sizes} make at least {parameters} parameters, "
                       f"more than {WEIGHTS} ({len(data)} bytes) can hold"
        )
    return data


_MISSING = object()


def _size(value: Any) -> str | None:
    """Why ``value`` is not a layer size (an integer >= 1), or None if it is one."""
    if value is _MISSING:
        return "is missing"
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        return f"must be an integer >= 1, got {value!r}"
    return None


def _sizes(value: Any) -> str | None:
    if value is _MISSING:
        return "is missing"
    if not isinstance(value, list) or any(_size(v) for v in value):
        return f"must be a list of integers >= 1, got {value!r}"
    return None


def _flag(value: Any) -> str | None:
    if value is _MISSING:
        return "is missing"
    return None if isinstance(value, bool) else f"must be true or false, got {value!r}"


def _digest(value: Any) -> str | None:
    if value is _MISSING:
        return (f"is missing: the manifest predates weight digests; retrain the policy, or add "
                f"the SHA-256 of a {WEIGHTS} you trust")
    if not (isinstance(value, str) and re.fullmatch(r"[0-9a-f]{64}", value)):
        return f"must be 64 hexadecimal digits, got {value!r}"
    return None


_FIELDS = {"obs_dim": _size, "n_actions": _size, "hidden_sizes": _sizes, "dueling": _flag,
           DIGEST: _digest}
"""The manifest fields `load_q_function` needs, each with its check."""


def load_policy(
    directory: str | os.PathLike[str],
    expected_obs_dim: int | None = None,
    expected_n_actions: int | None = None,
    view: View | None = None,
) -> GreedyQPolicy:
    """A greedy policy over a saved Q-network; its manifest is ``policy.q_function.manifest``."""
    return GreedyQPolicy(load_q_function(directory, expected_obs_dim, expected_n_actions), view)
