"""The scenes the simulator can build, by name: an explicit registry, not auto-discovery.

Each scene module (``sim/scenes/<name>.py``) exposes

- ``NAME``: its registry name;
- ``FAULT_KINDS``: the fault kinds ``build`` accepts (``FaultTruth.kind`` values);
- ``DEFAULT_PLATFORM``: one of :data:`anomap.sim.platforms.PLATFORM_NAMES`;
- ``DEFAULT_SENSORS``: sensor keys of :mod:`anomap.sim.rigs` (``lidar_vlp16``, ``rgb``, ...);
- ``build(*, seed, faults=(), state=0, params=None) -> Scene``: the site at one inspection
  state (state 0 is the baseline; the same seed is the same site);
- ``route_waypoints(scene) -> (K, 3)``: where the platform goes (floor points of a route, the
  corners of a survey area, or the capture points of a stop-and-capture rig).

:func:`get_scene` imports a module only when it is asked for, so ``anomap --help`` stays fast.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, cast

import numpy as np
from numpy.typing import NDArray

from anomap.errors import InputError
from anomap.sim.scene import Scene


class SceneModule(Protocol):
    """What a scene module provides (see the module docstring)."""

    NAME: str
    FAULT_KINDS: tuple[str, ...]
    DEFAULT_PLATFORM: str
    DEFAULT_SENSORS: tuple[str, ...]

    def build(
        self,
        *,
        seed: int,
        faults: Sequence[str] = (),
        state: int = 0,
        params: Mapping[str, Any] | None = None,
    ) -> Scene: ...

    def route_waypoints(self, scene: Scene) -> NDArray[np.float64]: ...


@dataclass(frozen=True, slots=True)
class SceneSpec:
    """A registered scene.

    module: import path of the scene module; reference: the seed paper it reproduces.
    platform_defaults: PlatformConfig fields this scene's rig needs (a mast height, an
        altitude), applied under the user's own settings.
    rig_defaults: mounting settings of :func:`anomap.sim.rigs.build_sim_rig` for this scene.
    default_duration_s: seconds a run records when the config gives no ``duration_s``; None:
        the platform's whole route. For a scene whose whole route is too long for a default
        run (docs/simulator.md, "Scenes").
    """

    name: str
    module: str
    summary: str
    reference: str
    platform_defaults: Mapping[str, Any] = field(default_factory=dict)
    rig_defaults: Mapping[str, Any] = field(default_factory=dict)
    default_duration_s: float | None = None


SCENES: dict[str, SceneSpec] = {
    "plenum": SceneSpec(
        "plenum",
        "anomap.sim.scenes.plenum",
        "ceiling plenum above an inspection opening: beams, pipes, ducts; displacement, "
        "foreign objects, water leaks",
        "STF-Inspector",
        # eight angles of the rotation platform (the scene's capture_yaw_steps); the DHT11
        platform_defaults={"captures_per_point": 8},
        rig_defaults={"env_model": "dht11"},
    ),
    "machine_room": SceneSpec(
        "machine_room",
        "anomap.sim.scenes.machine_room",
        "machine room walked by a quadruped: hot spots and air leaks on machines",
        "TA-Mapping (thermal/acoustic mapping)",
    ),
    "furnace": SceneSpec(
        "furnace",
        "anomap.sim.scenes.furnace",
        "anode baking furnace floor surveyed by a drone: narrow and wide pits",
        "Basmaji et al. (furnace pit survey)",
        # The whole floor (48 pits, 11 x 32 m) at the seed's 1.5 m with 80 %/60 % overlaps is
        # a 31 min flight and a 70 GB recording. A default run records the survey's first
        # minute: half of its first lane, along the western flue wall, with the first pits of
        # the three southern sections in view (~2.2 GB); --duration 1866 flies all of it.
        default_duration_s=60.0,
    ),
    "facade": SceneSpec(
        "facade",
        "anomap.sim.scenes.facade",
        "building facade: subsurface defects seen by a thermal camera",
        "IR-SfM",
    ),
    "soffit": SceneSpec(
        "soffit",
        "anomap.sim.scenes.soffit",
        "bridge soffit / parking garage ceiling: spalls, cracks, delaminations",
        "Charron et al. (SLAM-centric inspection)",
        # Charron et al. Sec. 4.2: the UGV's RGB, IR camera and VLP-16 are "mounted upwards"
        rig_defaults={"camera_pitch_deg": 90.0, "lidar_pitch_deg": 90.0},
    ),
}

#: The scene ``anomap demo`` simulates.
DEFAULT_SCENE = "machine_room"


def scene_names() -> tuple[str, ...]:
    """The registered scene names, in registry order."""
    return tuple(SCENES)


def scene_spec(name: str) -> SceneSpec:
    """The registry entry of ``name``; InputError listing the scenes for an unknown one."""
    spec = SCENES.get(name)
    if spec is None:
        import difflib

        close = difflib.get_close_matches(name, SCENES, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        msg = f"unknown scene {name!r}{hint}; the scenes are: {', '.join(SCENES)}"
        raise InputError(msg)
    return spec


def get_scene(name: str) -> SceneModule:
    """The scene module registered as ``name`` (imported now)."""
    spec = scene_spec(name)
    try:
        module = importlib.import_module(spec.module)
    except ModuleNotFoundError as err:
        if err.name != spec.module:
            raise
        msg = (
            f"scene {name!r} is registered but its module {spec.module} is not installed; "
            f"reinstall anomap or use another scene: {', '.join(SCENES)}"
        )
        raise InputError(msg) from err
    return cast(SceneModule, module)


def check_faults(name: str, faults: Sequence[str]) -> tuple[str, ...]:
    """``faults`` as a tuple, each one a fault kind of scene ``name``; InputError listing the
    scene's fault kinds for any other."""
    kinds = tuple(get_scene(name).FAULT_KINDS)
    for fault in faults:
        if fault not in kinds:
            import difflib

            close = difflib.get_close_matches(fault, kinds, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            msg = (
                f"scene {name!r} has no fault kind {fault!r}{hint}; its fault kinds are: "
                f"{', '.join(kinds)}"
            )
            raise InputError(msg)
    return tuple(faults)
