"""Building each method's policy from saved policies: the loaders the registry's entries name.

A loader takes the method's registry entry and a `LoadContext` and returns an object with
``reset()`` and ``act(observation)``. Saved Q-networks are checked against what the suite
gives today (method, observation keys and view, sizes) before they are used; torch is imported
only here, when a learned policy is loaded.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from usv_mujoco.experiments.methods.switches import LATER_SWITCHES, complete
from usv_mujoco.io import read_json
from usv_mujoco.suite import constants
from usv_mujoco.suite.observations import observation_spec
from usv_mujoco.suite.scenes import Readings
from usv_mujoco.suite.views import VIEW_NAME, ObservationView, scene_view
from usv_mujoco.vessel.model import assets_dir
from usv_mujoco.vessel.params import VesselParams

VESSEL = "vessel"
"""Manifest field: `VesselParams.identity` of the vessel the policy was trained on."""
SEES_PROPOSALS = "sees_proposals"
"""Manifest field of a method with sub-agents: whether its main agent also observes each
sub-agent's greedy action (`agents.ensemble.EnsembleAgent`)."""
SUB_AGENTS_DIR = "sub_agents"
"""A shipped method with sub-agents keeps the ones it was trained with in this folder of its
policy directory (each method's own policy may come from another training seed)."""
PROFILE = "profile"
"""Manifest field: the profile the policy was trained under (`registry.Profile.record`)."""
SUB_AGENT_DIGESTS = "sub_agent_sha256"
"""Manifest field of a method with sub-agents: the weights digest of each one it was trained
with, by method name; loading it with any other sub-agent is refused."""
RUN_POLICY = "policy"
"""A training run (``usv-mujoco train``) keeps its best-validated policy in this folder of its
run directory."""
GROUP_SEED = re.compile(r"^seed-(\d+)$")
"""Folders of a group of seeds trained together (``train --seeds``): ``seed-<s>``, a run each."""
LAYOUTS = ("a folder per method (the shipped policies, reproduce --train's), a training run's "
           "directory (train --seed: its policy/ is read), a group's seed-<s>/ (one seed), or "
           "a group's directory (train --seeds: every seed's run, one after the other)")
"""The policies directories every command reads (for help texts)."""
OTHER_PROFILE = "was trained under profile"
"""How a profile mismatch's message starts (after the policy's directory)."""

Manifest = dict[str, Any]
"""A policy's ``manifest.json`` as JSON reads it: its fields are checked one by one where they
are used, and it is written back to the file as it is."""


class MethodEntry(Protocol):
    """What a loader reads of its method's registry entry (`registry.Method`, which names the
    loaders here and so cannot be imported by them)."""

    name: str
    """Its name, the policy directory's."""
    scene: str | None
    """The scene whose observation keys it reads."""
    uses: tuple[str, ...]
    """The trained methods whose policies it loads (its sub-agents)."""
    readings: Readings
    """The scenes' readings it is evaluated under."""
    min_control_steps: int
    """A method with sub-agents: control steps a chosen sub-agent keeps control at least."""


Loader = Callable[[MethodEntry, "LoadContext"], Any]
"""A method's loader: its entry and a `LoadContext` -> a policy (``reset()``, ``act(obs)``)."""


SHIPPED_DIRS = {"default": "", "paper": "paper"}
"""Where each named profile's shipped policies lie, under ``assets/policies``: the default
profile's there, the paper profile's in its ``paper/`` folder (each its best-validated seed of an
8-seed run: `experiments.runs.seeds.select_by_validation`)."""


def default_policies_dir(profile: str = "default") -> Path:
    """The shipped policies of profile ``profile`` (a name; a variant ``<profile> with
    <switch>=<value>`` reads its named profile's), under ``assets/policies`` (`SHIPPED_DIRS`)."""
    base = profile.split(" with ", 1)[0]
    if base not in SHIPPED_DIRS:
        raise ValueError(f"no policies are shipped for profile {profile!r}; shipped: "
                         f"{list(SHIPPED_DIRS)}")
    root = assets_dir() / "policies"
    return root / SHIPPED_DIRS[base] if SHIPPED_DIRS[base] else root


def run_policy(directory: Path) -> Path | None:
    """The policy a training run's directory holds (``directory/policy/``, or ``directory``
    itself when it is a policy's folder); None when it holds neither."""
    for candidate in (directory / RUN_POLICY, directory):
        if (candidate / "manifest.json").is_file():
            return candidate
    return None


def method_dir(policies_dir: Path, name: str) -> Path:
    """The folder of method ``name``'s saved policy under ``policies_dir``: its own folder
    (``policies_dir/<name>/``), else a training run's policy when that is ``name``'s."""
    from agents.saved_policy import PolicyLoadError

    own = policies_dir / name
    run = None if own.is_dir() else run_policy(policies_dir)
    if run is None:
        return own  # loading it says what is missing
    trained = read_json(run / "manifest.json").get("method")
    if trained != name:
        raise PolicyLoadError(policies_dir, f"is a training run of {trained!r}, not of "
                                            f"{name!r}: give {name}'s run or a folder per method")
    return run


def group_runs(directory: Path) -> dict[int, Path]:
    """The seed runs of a group's directory (``train --seeds``), by seed: each ``seed-<s>/``
    that holds a run's policy; empty when ``directory`` is no group (it holds a policy or a
    folder per method instead)."""
    if not directory.is_dir() or run_policy(directory) is not None:
        return {}
    runs = {int(match[1]): path for path in directory.iterdir()
            if (match := GROUP_SEED.match(path.name)) and path.is_dir()
            and run_policy(path) is not None}
    return dict(sorted(runs.items()))


@dataclasses.dataclass(frozen=True)
class LoadContext:
    """What a loader may use besides the method's own entry."""

    policies_dir: Path
    """Directory holding one saved policy per trained method."""
    seed: int
    """Seed for stochastic policies."""
    vessel: VesselParams
    """The vessel the policy will drive (sizes the planner's hull)."""
    methods: Mapping[str, Any]
    """The registry, to resolve the methods an entry uses."""
    policy_vessel: VesselParams
    """The vessel the saved networks must have been trained on (`VesselParams.identity`)."""
    profile: Any
    """The profile the policy is evaluated under (`registry.Profile`); ``methods`` are its
    entries. A saved policy must agree with it on every switch that bears on its training."""
    unrecorded_profile: Any
    """The profile of a manifest that records none (written before profiles: the default)."""
    profiles: tuple[Any, ...] = ()
    """The named profiles (`registry.PROFILES`), to tell a policy's own."""
    allow_other_profile: bool = False
    """Load policies trained under another profile (a deliberate cross-profile study)."""


def load_q(method: MethodEntry, context: LoadContext) -> tuple[Any, ObservationView]:
    """The saved Q-function of a trained method with its view, checked against the suite (a
    main agent that sees its sub-agents' proposals reads them beyond the view)."""
    from agents.saved_policy import PolicyLoadError, load_q_function

    if not context.policies_dir.is_dir():
        if context.policies_dir.exists():
            raise ValueError(f"policies directory {context.policies_dir} is not a directory")
        raise FileNotFoundError(f"policies directory {context.policies_dir} does not exist")
    directory = method_dir(context.policies_dir, method.name)
    view = scene_view(method.scene, method.readings)
    q = load_q_function(directory)
    manifest = q.manifest
    if manifest.get("method") != method.name:
        raise PolicyLoadError(directory, f"manifest method {manifest.get('method')!r}, "
                                         f"expected {method.name!r}")
    if manifest.get("observation_view") != VIEW_NAME:
        raise PolicyLoadError(directory, f"observation view {manifest.get('observation_view')!r}"
                                         f" is not this package's {VIEW_NAME!r}")
    _check_vessel(directory, manifest, context.policy_vessel)
    _check_profile(directory, manifest, method.name, context)
    if manifest.get("observation_keys") != list(view.keys):
        raise PolicyLoadError(directory, f"observation keys {manifest.get('observation_keys')} "
                                         f"do not match the suite's {list(view.keys)}")
    from agents.ensemble import proposal_size

    courses = len(constants.ACTION_COURSES_RAD)  # the sizes are static: no environment is built
    expected = view.size(observation_spec(view.keys)) + proposal_size(
        len(method.uses), courses, _sees(directory, manifest, method))
    n_actions = len(method.uses) or courses
    if manifest["obs_dim"] != expected or manifest["n_actions"] != n_actions:
        raise PolicyLoadError(
            directory,
            f"sizes obs_dim={manifest['obs_dim']}, n_actions={manifest['n_actions']} do not "
            f"match the suite's {expected}, {n_actions}",
        )
    return q, view


def _sees(directory: Path, manifest: Manifest, method: MethodEntry) -> bool:
    """Whether a method's main agent sees its sub-agents' proposals (False without them)."""
    from agents.saved_policy import PolicyLoadError

    if not method.uses:
        return False
    sees = manifest.get(SEES_PROPOSALS)
    if not isinstance(sees, bool):
        raise PolicyLoadError(directory, f"manifest.json must say whether the main agent sees "
                                         f"its sub-agents' proposals ({SEES_PROPOSALS!r}: true "
                                         f"or false), got {sees!r}")
    return sees


def _check_vessel(directory: Path, manifest: Manifest, vessel: VesselParams) -> None:
    """Raise PolicyLoadError unless the manifest's vessel is ``vessel``."""
    from agents.saved_policy import PolicyLoadError

    expected = vessel.identity()
    trained = manifest.get(VESSEL)
    if not isinstance(trained, dict) or "sha256" not in trained:
        raise PolicyLoadError(directory, f"manifest.json does not say which vessel the policy "
                                         f"was trained on (no {VESSEL!r} record): retrain it")
    if trained["sha256"] != expected["sha256"]:
        raise PolicyLoadError(
            directory, f"was trained on the vessel {_vessel_name(trained)}, not on the vessel "
                       f"it is asked to drive, {_vessel_name(expected)}: retrain it on that "
                       f"vessel (a robustness study passes the vessel it was trained on)")


def _check_profile(directory: Path, manifest: Manifest, name: str,
                   context: LoadContext) -> None:
    """Raise PolicyLoadError unless the manifest's profile record is well formed and agrees
    with the context's on every switch and lever that bears on method ``name`` (with
    ``allow_other_profile`` they may differ: the policy acts under the context's levers)."""
    from agents.saved_policy import PolicyLoadError

    trained = manifest.get(PROFILE, context.unrecorded_profile.record())
    switches = trained.get("switches") if isinstance(trained, dict) else None
    levers = trained.get("levers", {}) if isinstance(trained, dict) else None
    if not isinstance(switches, dict) or not isinstance(levers, dict):
        raise PolicyLoadError(directory, f"manifest.json's {PROFILE!r} must be a record with "
                                         f"the profile's name, switches and any levers moved, "
                                         f"got {trained!r}")
    _check_levers(directory, levers, context.unrecorded_profile.levers)
    # A lever the record does not list is at its default (levers are recorded once moved),
    # and so is a switch added after the record was written.
    levers = {**dataclasses.asdict(context.unrecorded_profile.levers), **levers}
    switches = complete(switches)
    settings = {**switches, **levers}
    wanted = context.profile.settings()
    differ = [s for s in context.profile.bearing_on(name) if settings.get(s) != wanted[s]]
    if not differ or context.allow_other_profile:
        return
    theirs = ", ".join(f"{s}={settings.get(s)!r}" for s in differ)
    ours = ", ".join(f"{s}={wanted[s]!r}" for s in differ)
    raise PolicyLoadError(
        directory, f"{OTHER_PROFILE} {trained.get('name')!r} ({theirs}), not under the "
                   f"evaluation's {context.profile.name!r} ({ours}): evaluate it under "
                   f"{_own_flags(switches, levers, context)}")


def _check_levers(directory: Path, levers: dict[str, Any], defaults: Any) -> None:
    """Raise PolicyLoadError unless every recorded lever is one of ``defaults``' fields with a
    value of its type (a positive count)."""
    from agents.saved_policy import PolicyLoadError

    known = {f.name for f in dataclasses.fields(defaults)}
    for lever, value in levers.items():
        if lever not in known:
            raise PolicyLoadError(directory, f"manifest.json's {PROFILE!r} records an unknown "
                                             f"lever {lever!r}; valid levers: {sorted(known)}")
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise PolicyLoadError(directory, f"manifest.json's {PROFILE!r} records lever "
                                             f"{lever}={value!r}; it must be an integer >= 1")


def _own_flags(switches: dict[str, Any], levers: dict[str, Any], context: LoadContext) -> str:
    """The options that evaluate a policy under the switches and levers it was trained with."""
    def readings(values: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in values.items() if k not in LATER_SWITCHES}

    named = [p for p in context.profiles if readings(p.switches()) == readings(switches)]
    defaults = dataclasses.asdict(context.unrecorded_profile.levers)
    moved = [f"--lever {lever}={value}" for lever, value in levers.items()
             if value != defaults[lever]]
    if named:
        moved = [*(f"--switch {k}={v}" for k, v in switches.items()
                   if k in LATER_SWITCHES and v != named[0].switches()[k]), *moved]
        return (f"its own profile ({' '.join([f'--profile {named[0].name}', *moved])}), or "
                f"allow other profiles (--any-profile)")
    return (f"another profile ({' '.join(['--any-profile', *moved])}): no named profile has "
            f"its switches")


def _vessel_name(identity: dict[str, Any]) -> str:
    preset = identity.get("preset")
    name = f"preset {preset!r}" if preset else "(no preset)"
    return f"{name}, parameters SHA-256 {str(identity.get('sha256'))[:12]}..."


def sub_agents(method: MethodEntry,
               context: LoadContext) -> tuple[list[Any], list[ObservationView]]:
    """The Q-functions of the methods ``method`` uses, with their views: from its own
    `SUB_AGENTS_DIR` if it has one, else the policies directory's; a training run without
    one reads those its profile ships, as ``train`` does by default (the digests its
    manifest pins refuse any others)."""
    folder = method_dir(context.policies_dir, method.name)
    own = folder / SUB_AGENTS_DIR
    if own.is_dir():
        context = dataclasses.replace(context, policies_dir=own)
    elif folder != context.policies_dir / method.name:  # a training run's policy
        shipped = default_policies_dir(context.profile.name)
        return sub_agents(method, dataclasses.replace(context, policies_dir=shipped))
    loaded = [load_q(context.methods[name], context) for name in method.uses]
    return [q for q, _ in loaded], [view for _, view in loaded]


def greedy_q(method: MethodEntry, context: LoadContext):
    """A greedy policy over the method's own saved Q-network."""
    from agents.policy import GreedyQPolicy

    return GreedyQPolicy(*load_q(method, context))


def ensemble(method: MethodEntry, context: LoadContext):
    """The main agent over the sub-agents it was trained with (their digests are pinned),
    acting with the evaluation profile's minimum time in control (a policy trained with
    another one loads only with ``allow_other_profile``)."""
    from agents.ensemble import EnsembleAgent

    main, view = load_q(method, context)
    subs, sub_views = sub_agents(method, context)
    _check_pins(method, context, main.manifest, subs)
    return EnsembleAgent(main, subs, sub_views, view, main.manifest[SEES_PROPOSALS],
                         method.min_control_steps)


def _check_pins(method: MethodEntry, context: LoadContext, manifest: Manifest,
                subs: list[Any]) -> None:
    """Raise PolicyLoadError unless ``subs`` are the sub-agents the manifest pins."""
    from agents.saved_policy import DIGEST, PolicyLoadError

    directory = method_dir(context.policies_dir, method.name)
    pins = manifest.get(SUB_AGENT_DIGESTS)
    if not isinstance(pins, dict):
        raise PolicyLoadError(directory, f"manifest.json has no {SUB_AGENT_DIGESTS} pinning "
                                         f"the sub-agents {list(method.uses)} it was trained with")
    for name, sub in zip(method.uses, subs, strict=True):
        if pins.get(name) != sub.manifest[DIGEST]:
            raise PolicyLoadError(
                directory, f"was trained with a sub-agent {name} whose weights have SHA-256 "
                           f"{pins.get(name)}, but the {name} found has "
                           f"{sub.manifest[DIGEST]}: retrain it or restore that sub-agent"
            )


def voting(rule: str) -> Loader:
    """A loader of the voting rule ``rule`` over the method's sub-agents."""

    def load(method: MethodEntry, context: LoadContext):
        from agents.voting import VotingPolicy

        return VotingPolicy(*sub_agents(method, context), rule=rule)

    return load


def astar_orca(method: MethodEntry, context: LoadContext):
    """The A* + ORCA planner sized for the context's vessel."""
    from usv_mujoco.planners.astar_orca import AStarOrcaPlanner

    return AStarOrcaPlanner(context.vessel.hull_radius)


class RandomPolicy:
    """Uniformly random course, seeded per episode; a floor for every other method."""

    def __init__(self, seed: int = 0) -> None:
        self._seed = seed
        self._rng = np.random.default_rng(seed)

    def act(self, observation: Any) -> int:
        return int(self._rng.integers(len(constants.ACTION_COURSES_RAD)))

    def seed_episode(self, episode_seed: int) -> None:
        """Restart the action stream for an episode, so results do not depend on order."""
        self._rng = np.random.default_rng([self._seed, episode_seed])

    def reset(self) -> None:
        """Nothing else to reset."""


def random_course(method: MethodEntry, context: LoadContext) -> RandomPolicy:
    """Uniformly random course indices."""
    return RandomPolicy(context.seed)
