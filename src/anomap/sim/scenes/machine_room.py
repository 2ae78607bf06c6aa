"""Machine room: the industrial-robot laboratory of TA-Mapping.

A quadruped (Spot on Autowalk) walks a pre-recorded route through a lab with operating
manipulators and auxiliary equipment (TA-Mapping Sec. 3.2–3.3), carrying an Ouster OS-1-32, a FLIR
A70 thermal camera and a Sorama L642v+ acoustic camera (Sec. 3.1). Alarms are raised above 50 °C
and 50 dB (Sec. 4.3); the seed's thermal map marks points above 35 °C (Sec. 5.3).

The room is built so that the fusion stage has exactly one right answer:

* a **test board** (seed Fig. 3: 4 pneumatic and 8 electrical modules) whose malfunctioning relay
  is hot (above the 50 °C alarm; the seed's board exceeded 35 °C, Fig. 9) and whose pneumatic
  valve just below it leaks compressed air (above 50 dB, Fig. 7): "the only element that exceeds
  both thermal and acoustic alarm levels simultaneously" (Sec. 5.2); a correctly operating
  module is warm but below 35 °C (Fig. 9 (2));
* a **hot silent radiator** on a wall (> 50 °C, no sound): a thermal-only alarm;
* a **loud cool manipulator** with a pneumatic suction cup (Fig. 8; > 50 dB at ambient
  temperature): an acoustic-only alarm;
* a **computer display at about 40 °C** (Fig. 9): above the 35 °C mapping threshold, below the
  50 °C alarm: a warning at most;
* the leak sits 0.55 m above the hard floor, so the floor gives a strong acoustic reflection
  (the seed's "reflections from walls", Sec. 5.3): the sensor model computes it from the
  geometry; its image source is recorded so a test can check that it is not a finding.

Every other surface stays below 35 °C and every other sound source below 50 dB. Floor, walls
and ceiling are separate objects labelled ``floor``, ``wall``, ``ceiling`` (single planar quads
facing into the room), so the acoustic model can find the reflecting planes.

Layout (map frame, metres, z up): the room spans ``[0, L] x [0, W] x [0, H]``, floor at z = 0.
The layout depends only on ``seed`` (a small shift of every piece of equipment); ``state``
changes the ambient air (±1 °C, ±5 % RH), a slight thermal drift per object and ±0.5 dB on each
source; ``faults`` (``hot_spot``, ``air_leak``) add a hot spot or a leak on a random machine of
the ``machine`` group (never on the board, radiator, loud manipulator or display), each on a
different machine, each a new expected alarm. Its :class:`FaultTruth` has ``kind`` the fault
kind, ``object_id`` the machine, ``position`` the spot's centre or the leak's position, and
``params``: ``temperature_c``, ``delta_t_c``, ``radius_m`` (hot spot) or ``spl_db_at_1m``,
``direction``, ``beam_half_angle_deg`` (leak).

``Scene.metadata`` keys (JSON-ready):

``scene``, ``seed``, ``state``, ``faults``, ``params`` (``dataclasses.asdict`` of the params)
    as in the other scene builders.
``alarm_thresholds``
    ``{"thermal_c": 50.0, "acoustic_db": 50.0, "thermal_map_c": 35.0}`` (Sec. 4.3, 5.3).
``expected_findings``
    list of dicts ``{"id", "kind", "object_id", "object_name", "position_m", "modalities",
    "values"}``; ``kind`` is ``"alarm"`` (a confident finding: the board with modalities
    ``["thermal", "acoustic"]``, the radiator ``["thermal"]``, the loud manipulator
    ``["acoustic"]``, plus one per injected fault), ``"warning"`` (the display: above 35 °C,
    below 50 °C) or ``"reflection"`` (the floor's image of the board's leak: ``position_m`` is
    the image source, ``values`` names the plane and the real source). The board's entry also
    has ``thermal_position_m`` and ``acoustic_position_m``.
``expected_alarm_count``
    the number of ``"alarm"`` entries (3 without faults).
``reflectors``
    ``[{"object_id", "name", "label", "point_m", "normal"}]``: the room's planes, normals into
    the room.
``objects``
    ``[{"instance_id", "name", "label", "kind", "center_m"}]``.
``route_waypoints_m``, ``capture_poses``
    what :func:`route_waypoints` and :func:`capture_poses` return, as lists.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.errors import InputError
from anomap.sim import geometry as geo
from anomap.sim.scene import AcousticSource, FaultTruth, Material, Scene, SceneObject, SurfacePatch
from anomap.sim.scenes._params import check_faults, resolve_params

FloatArray = NDArray[np.float64]

NAME = "machine_room"
FAULT_KINDS: tuple[str, ...] = ("hot_spot", "air_leak")
#: TA-Mapping Sec. 3.3: Spot repeats a pre-recorded Autowalk route through waypoints.
DEFAULT_PLATFORM = "ground_route"
#: TA-Mapping Sec. 3.1: Ouster OS-1-32 (its IMU aligns scans, Sec. 4.2), FLIR A70, Sorama L642v+.
DEFAULT_SENSORS: tuple[str, ...] = ("lidar_os1_32", "thermal_a70", "acoustic", "imu")


@dataclass(frozen=True)
class MachineRoomParams:
    """Sizes, temperatures and sound levels. TA-Mapping gives thresholds and sensors, not the
    lab's dimensions; values not in the seed are typical ones, said so."""

    room_m: tuple[float, float, float] = (10.0, 8.0, 3.5)
    """Room length x, width y, height z (the seed's lab, Fig. 13, without numbers)."""
    layout_jitter_m: float = 0.15
    """Seed-dependent shift of each piece of equipment (uniform ±)."""
    ambient_temperature_c: float = 22.0
    ambient_humidity: float = 0.40
    ambient_jitter_c: float = 1.0
    humidity_jitter: float = 0.05
    drift_sigma_c: float = 0.2
    spl_jitter_db: float = 0.5
    """State-to-state nuisance (uniform ± for ambient, SPL; normal σ for the per-object drift)."""
    alarm_thermal_c: float = 50.0
    alarm_acoustic_db: float = 50.0
    """TA-Mapping Sec. 4.3: alarm levels "set above 50 °C" and "above 50 dB"."""
    thermal_map_c: float = 35.0
    """TA-Mapping Sec. 5.3: "points with temperature above 35 °C are marked with red"."""
    board_center_xy_m: tuple[float, float] = (3.0, 0.7)
    """Near the south wall, facing the room (+y), ~3.1 m from the route: far enough that the
    floor's mirror image of the leak is inside the acoustic camera's 51° vertical field of view
    (TA-Mapping Sec. 3.1) for a level camera ~0.7 m above the floor."""
    board_size_m: tuple[float, float] = (1.2, 0.8)
    board_bottom_z_m: float = 0.35
    board_temperature_c: float = 26.0
    relay_temperature_c: float = 68.0
    """The malfunctioning relay: above the 50 °C alarm (the seed's board exceeded 35 °C)."""
    relay_radius_m: float = 0.035
    healthy_module_temperature_c: float = 33.0
    """A correctly operating module (Fig. 9 (2)): warm, below the 35 °C map threshold."""
    leak_height_m: float = 0.55
    """The leaking valve, 0.55 m above the hard floor: a strong floor reflection."""
    leak_spl_db: float = 68.0
    """dB at 1 m; above 50 dB out to 10^(18/20) = 7.9 m (free field)."""
    leak_beam_half_angle_deg: float = 90.0
    radiator_temperature_c: float = 62.0
    radiator_center_yz_m: tuple[float, float] = (5.5, 0.45)
    radiator_size_m: tuple[float, float, float] = (0.10, 1.2, 0.6)
    loud_manipulator_xy_m: tuple[float, float] = (7.4, 1.3)
    suction_spl_db: float = 64.0
    """The manipulator's pneumatic suction cup (Fig. 8), dB at 1 m."""
    manipulator_warmth_c: float = 1.5
    """Manipulators' surfaces above ambient (running motors, well below 35 °C)."""
    display_temperature_c: float = 40.0
    """TA-Mapping Sec. 5.2: "a computer display operating in the temperature range of
    approximately 40 °C"."""
    display_xy_m: tuple[float, float] = (8.4, 7.4)
    cnc_hum_spl_db: float = 44.0
    """A machine's fan hum: a source below the 50 dB alarm even at 1 m."""
    hot_spot_temperature_c: tuple[float, float] = (55.0, 85.0)
    hot_spot_radius_m: tuple[float, float] = (0.04, 0.10)
    air_leak_spl_db: tuple[float, float] = (58.0, 72.0)
    """Injected faults: above the alarms (TA-Mapping Sec. 4.3) by a clear margin."""
    route_y_m: tuple[float, float] = (3.8, 5.0)
    route_x_m: tuple[float, float] = (1.8, 8.2)
    """The walking loop in the free middle of the room (TA-Mapping Fig. 4b: waypoints)."""
    route_step_m: float = 0.5


# --------------------------------------------------------------------------------------------
# materials

EPOXY_FLOOR = Material(
    "epoxy_concrete_floor", (0.45, 0.47, 0.45), "concrete", 0.03, 0.1, 0.92, 0.45
)
PAINTED_WALL = Material("painted_wall", (0.80, 0.80, 0.77), "painted", 0.05, 0.06, 0.92, 0.7)
CEILING = Material("ceiling_panels", (0.85, 0.85, 0.83), "tile", 0.6, 0.08, 0.90, 0.7)
BOARD = Material("test_board_panel", (0.30, 0.32, 0.36), "painted", 0.05, 0.1, 0.90, 0.5)
MODULE = Material(
    "module_plastic", (0.15, 0.15, 0.17), "none", emissivity=0.92, lidar_reflectivity=0.3
)
RADIATOR = Material("radiator_white", (0.90, 0.90, 0.88), "painted", 0.03, 0.05, 0.93, 0.8)
ROBOT = Material("robot_orange", (0.90, 0.45, 0.08), "painted", 0.05, 0.05, 0.90, 0.6)
MACHINE = Material("machine_grey", (0.62, 0.64, 0.66), "painted", 0.05, 0.08, 0.90, 0.6)
CABINET = Material("cabinet_ral7035", (0.78, 0.79, 0.77), "painted", 0.05, 0.05, 0.90, 0.7)
STEEL = Material("brushed_steel", (0.60, 0.61, 0.63), "metal", 0.02, 0.1, 0.30, 0.6)
WOOD = Material(
    "desk_laminate", (0.70, 0.60, 0.45), "none", emissivity=0.90, lidar_reflectivity=0.6
)
SCREEN = Material("lcd_screen", (0.05, 0.06, 0.08), "screen", 0.01, 0.3, 0.90, 0.2, 0.2)


# --------------------------------------------------------------------------------------------
# helpers


@dataclass
class _Part:
    instance_id: int
    name: str
    label: str
    kind: str
    mesh: geo.Mesh
    material: Material
    temperature_c: float  # nominal, at the nominal ambient
    #: visible faces where a fault may go: (centre, outward normal, half-extent u, v vectors)
    sites: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = field(default_factory=list)
    eligible: bool = False  # a machine that may take an injected fault
    follows_ambient: bool = True


def _xyz(a: Any) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in np.asarray(a, dtype=np.float64).ravel())
    return x, y, z


def _list(a: Any) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=np.float64).ravel()]


def _center(mesh: geo.Mesh) -> FloatArray:
    v = mesh[0]
    return np.asarray((v.min(axis=0) + v.max(axis=0)) / 2.0)


def _site(
    center: Any, normal: Any, u: Any, v: Any
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    return (
        np.asarray(center, np.float64),
        np.asarray(normal, np.float64),
        np.asarray(u, np.float64),
        np.asarray(v, np.float64),
    )


def _resolve_params(params: MachineRoomParams | Mapping[str, Any] | None) -> MachineRoomParams:
    return resolve_params(MachineRoomParams, params, scene=NAME)


def _check_faults(faults: Sequence[str]) -> None:
    check_faults(faults, FAULT_KINDS, scene=NAME)


def _legs(
    cx: float, cy: float, sx: float, sy: float, top_z: float, leg: float = 0.05
) -> list[geo.Mesh]:
    """Four legs under a table top of size (sx, sy) centred at (cx, cy), from the floor to
    ``top_z``."""
    out = []
    for ix in (-1.0, 1.0):
        for iy in (-1.0, 1.0):
            x = cx + ix * (sx / 2 - leg)
            y = cy + iy * (sy / 2 - leg)
            out.append(geo.box((x, y, top_z / 2), (leg, leg, top_z)))
    return out


def _manipulator(x: float, y: float, facing: float) -> geo.Mesh:
    """A six-axis arm on a pedestal, reaching ``facing`` (+1: +y, −1: −y) down to a suction
    cup whose tip is at z = 0.90 m, 0.7 m from the base axis."""
    reach = 0.7 * facing
    return geo.merge(
        [
            geo.cylinder((x, y, 0.0), (x, y, 0.5), 0.18, segments=24),
            geo.box((x, y, 0.6), (0.26, 0.26, 0.2)),
            geo.box((x, y, 1.0), (0.14, 0.14, 0.6)),
            geo.box((x, y + reach / 2, 1.36), (0.12, abs(reach) + 0.12, 0.12)),
            geo.cylinder((x, y + reach, 1.30), (x, y + reach, 0.95), 0.04, segments=16),
            geo.cylinder((x, y + reach, 0.95), (x, y + reach, 0.90), 0.05, segments=16),
        ]
    )


# --------------------------------------------------------------------------------------------
# layout (seed only)


def _layout(seed: int, p: MachineRoomParams) -> tuple[list[_Part], dict[str, Any]]:
    """The room's parts and the designed configuration (positions of the relay, leak, ...)."""
    rng = np.random.default_rng(seed)
    parts: list[_Part] = []
    design: dict[str, Any] = {}
    L, W, H = p.room_m
    amb = p.ambient_temperature_c

    def add(
        name: str, label: str, kind: str, mesh: geo.Mesh, material: Material, temp_c: float
    ) -> _Part:
        part = _Part(len(parts) + 1, name, label, kind, mesh, material, temp_c)
        parts.append(part)
        return part

    def shift() -> FloatArray:
        return np.asarray(rng.uniform(-p.layout_jitter_m, p.layout_jitter_m, 2))

    # the room: planar quads facing in
    add("floor", "floor", "floor", geo.quad((0, 0, 0), (L, 0, 0), (0, W, 0)), EPOXY_FLOOR, amb)
    add(
        "ceiling",
        "ceiling",
        "ceiling",
        geo.quad((0, 0, H), (0, W, 0), (L, 0, 0)),
        CEILING,
        amb + 0.5,
    )
    add("wall_south", "wall", "wall", geo.quad((0, 0, 0), (0, 0, H), (L, 0, 0)), PAINTED_WALL, amb)
    add("wall_north", "wall", "wall", geo.quad((0, W, 0), (L, 0, 0), (0, 0, H)), PAINTED_WALL, amb)
    add("wall_west", "wall", "wall", geo.quad((0, 0, 0), (0, W, 0), (0, 0, H)), PAINTED_WALL, amb)
    add("wall_east", "wall", "wall", geo.quad((L, 0, 0), (0, 0, H), (0, W, 0)), PAINTED_WALL, amb)

    # the test board: a panel facing +y on two feet, 8 electrical modules above 4 valves
    bx, by = np.asarray(p.board_center_xy_m) + shift() * [1.0, 0.0]  # stays near its wall
    bw, bh = p.board_size_m
    t = 0.04
    z0 = p.board_bottom_z_m
    front = by + t / 2
    pieces = [geo.box((bx, by, z0 + bh / 2), (bw, t, bh))]
    for side in (-1.0, 1.0):
        xf = bx + side * (bw / 2 - 0.04)
        pieces.append(geo.box((xf, by, z0 / 2), (0.04, 0.04, z0)))  # post
        pieces.append(geo.box((xf, by, 0.02), (0.06, 0.45, 0.04)))  # foot
    module_z = z0 + bh - 0.42  # electrical row
    valve_z = p.leak_height_m  # pneumatic row
    module_xs = bx + np.linspace(-0.42, 0.42, 8)
    valve_xs = bx + np.linspace(-0.30, 0.30, 4)
    for x in module_xs:
        pieces.append(geo.box((x, front + 0.015, module_z), (0.08, 0.03, 0.06)))
    for x in valve_xs:
        pieces.append(geo.box((x, front + 0.02, valve_z), (0.06, 0.04, 0.05)))
    board = add(
        "test_board", "test_board", "test_board", geo.merge(pieces), BOARD, p.board_temperature_c
    )
    hot = 5  # the malfunctioning relay, above the leaking valve
    leaky = 2
    design["relay_center_m"] = [float(module_xs[hot]), front + 0.03, module_z]
    design["healthy_module_center_m"] = [float(module_xs[1]), front + 0.03, module_z]
    design["leak_position_m"] = [float(valve_xs[leaky]), front + 0.04 + 0.005, valve_z]
    design["board_id"] = board.instance_id
    # module 5 sits at x = bx + 0.18, valve 2 at bx + 0.10: 0.19 m apart, one finding

    # the hot silent radiator on the west wall
    ry = p.radiator_center_yz_m[0] + shift()[1]
    rsx, rsy, rsz = p.radiator_size_m
    rz = p.radiator_center_yz_m[1]
    radiator = add(
        "radiator",
        "radiator",
        "panel_radiator",
        geo.box((0.05 + rsx / 2, ry, rz), (rsx, rsy, rsz)),
        RADIATOR,
        p.radiator_temperature_c,
    )
    radiator.follows_ambient = False
    design["radiator_front_m"] = [0.05 + rsx, float(ry), rz]

    # the loud, cool manipulator (reaching +y) above its work table
    mx, my = np.asarray(p.loud_manipulator_xy_m) + shift()
    loud = add(
        "manipulator_1",
        "manipulator",
        "manipulator_suction",
        _manipulator(mx, my, 1.0),
        ROBOT,
        amb + p.manipulator_warmth_c,
    )
    design["loud_id"] = loud.instance_id
    design["suction_position_m"] = [float(mx), float(my) + 0.7, 0.88]
    add(
        "work_table_1",
        "table",
        "table",
        geo.merge(
            [geo.box((mx, my + 0.8, 0.74), (0.8, 0.6, 0.04)), *_legs(mx, my + 0.8, 0.8, 0.6, 0.72)]
        ),
        STEEL,
        amb,
    )

    # the conveyor between board and manipulator
    cx, cy = np.array([5.2, 1.3]) + shift()
    conveyor = add(
        "conveyor",
        "machine",
        "conveyor",
        geo.merge([geo.box((cx, cy, 0.78), (1.8, 0.5, 0.14)), *_legs(cx, cy, 1.8, 0.5, 0.71)]),
        MACHINE,
        amb + 0.5,
    )
    conveyor.eligible = True
    conveyor.sites.append(_site((cx, cy + 0.25, 0.78), (0, 1, 0), (0.7, 0, 0), (0, 0, 0.04)))

    # the quiet manipulator on the north side, reaching −y
    qx, qy = np.array([5.2, 6.9]) + shift()
    quiet = add(
        "manipulator_2",
        "machine",
        "manipulator_idle",
        _manipulator(qx, qy, -1.0),
        ROBOT,
        amb + p.manipulator_warmth_c,
    )
    quiet.eligible = True
    quiet.sites.append(_site((qx, qy - 0.13, 0.6), (0, -1, 0), (0.09, 0, 0), (0, 0, 0.06)))
    quiet.sites.append(_site((qx, qy - 0.07, 1.0), (0, -1, 0), (0.04, 0, 0), (0, 0, 0.2)))

    # a CNC machine against the north wall (front face −y), with a fan hum below the alarm
    nx_, ny_ = np.array([2.1, 6.9]) + shift()
    cnc = add(
        "cnc_machine",
        "machine",
        "cnc_machine",
        geo.box((nx_, ny_, 0.9), (1.6, 1.0, 1.8)),
        MACHINE,
        amb + 4.0,
    )
    cnc.eligible = True
    cnc.sites.append(_site((nx_, ny_ - 0.5, 1.0), (0, -1, 0), (0.6, 0, 0), (0, 0, 0.5)))
    design["cnc_hum_m"] = [float(nx_) + 0.5, float(ny_) - 0.5 - 0.01, 1.5]
    design["cnc_id"] = cnc.instance_id

    # an electrical cabinet against the east wall (front face −x)
    ey = 3.9 + shift()[1]
    cabinet = add(
        "control_cabinet",
        "machine",
        "control_cabinet",
        geo.box((L - 0.25, ey, 1.0), (0.4, 0.8, 2.0)),
        CABINET,
        amb + 6.0,
    )
    cabinet.eligible = True
    cabinet.sites.append(_site((L - 0.45, ey, 1.1), (-1, 0, 0), (0, 0.3, 0), (0, 0, 0.5)))

    # the desk and the warm display near the north wall (screen facing −y)
    dx, dy = np.asarray(p.display_xy_m) + shift()
    add(
        "desk",
        "desk",
        "desk",
        geo.merge([geo.box((dx, dy, 0.76), (1.2, 0.6, 0.04)), *_legs(dx, dy, 1.2, 0.6, 0.74)]),
        WOOD,
        amb,
    )
    display = add(
        "display",
        "display",
        "computer_display",
        geo.merge(
            [
                geo.box((dx, dy - 0.05, 1.06), (0.55, 0.04, 0.33)),
                geo.box((dx, dy, 0.88), (0.05, 0.03, 0.20)),
                geo.box((dx, dy, 0.785), (0.22, 0.18, 0.01)),
            ]
        ),
        SCREEN,
        p.display_temperature_c,
    )
    display.follows_ambient = False
    design["display_front_m"] = [float(dx), float(dy) - 0.07, 1.06]
    design["display_id"] = display.instance_id
    return parts, design


# --------------------------------------------------------------------------------------------
# the builder


def build(
    *,
    seed: int = 0,
    faults: Sequence[str] = (),
    state: int = 0,
    params: MachineRoomParams | Mapping[str, Any] | None = None,
) -> Scene:
    """The lab of ``seed`` at inspection ``state`` with ``faults`` (``hot_spot``, ``air_leak``;
    repeats allowed, each on a different machine) applied.

    Deterministic: layout from ``np.random.default_rng(seed)``, nuisance from
    ``default_rng([seed, state])``, fault k from ``default_rng([seed, state, 1, k])``.
    """
    p = _resolve_params(params)
    _check_faults(faults)
    parts, design = _layout(seed, p)
    by_name = {q.name: q for q in parts}
    board, radiator, loud, display = (
        by_name[n] for n in ("test_board", "radiator", "manipulator_1", "display")
    )

    srng = np.random.default_rng([seed, state])
    d_ambient = float(srng.uniform(-p.ambient_jitter_c, p.ambient_jitter_c))
    d_humidity = float(srng.uniform(-p.humidity_jitter, p.humidity_jitter))
    drift = srng.normal(0.0, p.drift_sigma_c, len(parts))
    spl_drift = srng.uniform(-p.spl_jitter_db, p.spl_jitter_db, 3)
    ambient_c = p.ambient_temperature_c + d_ambient
    humidity = float(np.clip(p.ambient_humidity + d_humidity, 0.05, 0.99))
    temps = {
        q.instance_id: q.temperature_c + (d_ambient if q.follows_ambient else 0.0) + float(dq)
        for q, dq in zip(parts, drift, strict=True)
    }

    # the designed patches and sources
    relay_c = np.asarray(design["relay_center_m"])
    patches = [
        SurfacePatch(
            board.instance_id,
            "disk",
            center=_xyz(relay_c),
            radius_m=p.relay_radius_m,
            delta_t_c=p.relay_temperature_c - temps[board.instance_id],
            label="relay_malfunction",
        ),
        SurfacePatch(
            board.instance_id,
            "disk",
            center=_xyz(design["healthy_module_center_m"]),
            radius_m=p.relay_radius_m,
            delta_t_c=p.healthy_module_temperature_c - temps[board.instance_id],
            label="healthy_module",
        ),
    ]
    leak_spl = p.leak_spl_db + float(spl_drift[0])
    suction_spl = p.suction_spl_db + float(spl_drift[1])
    sources = [
        AcousticSource(
            _xyz(design["leak_position_m"]),
            leak_spl,
            board.instance_id,
            (0.0, 1.0, 0.0),
            p.leak_beam_half_angle_deg,
            "air_leak",
        ),
        AcousticSource(
            _xyz(design["suction_position_m"]),
            suction_spl,
            loud.instance_id,
            (0.0, 0.0, -1.0),
            180.0,
            "suction_cup",
        ),
        AcousticSource(
            _xyz(design["cnc_hum_m"]),
            p.cnc_hum_spl_db + float(spl_drift[2]),
            design["cnc_id"],
            (0.0, -1.0, 0.0),
            90.0,
            "fan_hum",
        ),
    ]

    leak_m = np.asarray(design["leak_position_m"])
    findings: list[dict[str, Any]] = [
        {
            "id": "test_board",
            "kind": "alarm",
            "object_id": board.instance_id,
            "object_name": board.name,
            "position_m": _list((relay_c + leak_m) / 2),
            "thermal_position_m": _list(relay_c),
            "acoustic_position_m": _list(leak_m),
            "modalities": ["thermal", "acoustic"],
            "values": {"temperature_c": p.relay_temperature_c, "spl_db_at_1m": leak_spl},
        },
        {
            "id": "radiator",
            "kind": "alarm",
            "object_id": radiator.instance_id,
            "object_name": radiator.name,
            "position_m": list(design["radiator_front_m"]),
            "modalities": ["thermal"],
            "values": {"temperature_c": temps[radiator.instance_id]},
        },
        {
            "id": "loud_manipulator",
            "kind": "alarm",
            "object_id": loud.instance_id,
            "object_name": loud.name,
            "position_m": list(design["suction_position_m"]),
            "modalities": ["acoustic"],
            "values": {"spl_db_at_1m": suction_spl, "temperature_c": temps[loud.instance_id]},
        },
        {
            "id": "display",
            "kind": "warning",
            "object_id": display.instance_id,
            "object_name": display.name,
            "position_m": list(design["display_front_m"]),
            "modalities": ["thermal"],
            "values": {"temperature_c": temps[display.instance_id]},
        },
        {
            "id": "floor_reflection_of_test_board_leak",
            "kind": "reflection",
            "object_id": parts[0].instance_id,
            "object_name": "floor",
            "position_m": [float(leak_m[0]), float(leak_m[1]), -float(leak_m[2])],
            "modalities": ["acoustic"],
            "values": {
                "plane": "floor",
                "source": "test_board",
                "source_position_m": _list(leak_m),
            },
        },
    ]

    # injected faults, each on a different eligible machine
    used: set[int] = set()
    truths: list[FaultTruth] = []
    for k, kind in enumerate(faults):
        frng = np.random.default_rng([seed, state, 1, k])
        options = [q for q in parts if q.eligible and q.instance_id not in used]
        if not options:
            msg = (
                f"no machine left for fault {kind!r} in scene {NAME!r}: "
                f"ask for at most {len(used)} faults"
            )
            raise InputError(msg)
        host = options[int(frng.integers(len(options)))]
        used.add(host.instance_id)
        c, n, u, v = host.sites[int(frng.integers(len(host.sites)))]
        a, b = frng.uniform(-0.6, 0.6, 2)
        where = c + a * u + b * v
        fault_id = k + 1
        if kind == "hot_spot":
            target_c = float(frng.uniform(*p.hot_spot_temperature_c))
            radius = float(frng.uniform(*p.hot_spot_radius_m))
            delta = target_c - temps[host.instance_id]
            patches.append(
                SurfacePatch(
                    host.instance_id,
                    "disk",
                    center=_xyz(where),
                    radius_m=radius,
                    delta_t_c=delta,
                    label="hot_spot",
                )
            )
            fparams: dict[str, Any] = {
                "class": kind,
                "temperature_c": target_c,
                "delta_t_c": delta,
                "radius_m": radius,
            }
            modalities = ["thermal"]
            values: dict[str, Any] = {"temperature_c": target_c}
        else:
            spl = float(frng.uniform(*p.air_leak_spl_db))
            where = where + 0.005 * n
            sources.append(
                AcousticSource(_xyz(where), spl, host.instance_id, _xyz(n), 90.0, "air_leak")
            )
            fparams = {
                "class": kind,
                "spl_db_at_1m": spl,
                "direction": _list(n),
                "beam_half_angle_deg": 90.0,
            }
            modalities = ["acoustic"]
            values = {"spl_db_at_1m": spl}
        fparams["object_name"] = host.name
        truths.append(FaultTruth(fault_id, kind, host.instance_id, _xyz(where), fparams))
        findings.append(
            {
                "id": f"fault_{fault_id}_{kind}",
                "kind": "alarm",
                "object_id": host.instance_id,
                "object_name": host.name,
                "position_m": _list(where),
                "modalities": modalities,
                "values": values,
            }
        )

    objects = tuple(
        SceneObject(
            q.instance_id,
            q.name,
            q.label,
            np.ascontiguousarray(q.mesh[0], np.float64),
            np.ascontiguousarray(q.mesh[1], np.int32),
            q.material,
            float(temps[q.instance_id]),
        )
        for q in parts
    )
    L, W, H = p.room_m
    reflectors = []
    for q in parts[:6]:
        v, tri = q.mesh
        nrm = np.cross(v[tri[0, 1]] - v[tri[0, 0]], v[tri[0, 2]] - v[tri[0, 0]])
        reflectors.append(
            {
                "object_id": q.instance_id,
                "name": q.name,
                "label": q.label,
                "point_m": _list(v.mean(axis=0)),
                "normal": _list(nrm / np.linalg.norm(nrm)),
            }
        )
    metadata: dict[str, Any] = {
        "scene": NAME,
        "seed": int(seed),
        "state": int(state),
        "faults": list(faults),
        "params": dataclasses.asdict(p),
        "alarm_thresholds": {
            "thermal_c": p.alarm_thermal_c,
            "acoustic_db": p.alarm_acoustic_db,
            "thermal_map_c": p.thermal_map_c,
        },
        "expected_findings": findings,
        "expected_alarm_count": sum(1 for f in findings if f["kind"] == "alarm"),
        "reflectors": reflectors,
        "objects": [
            {
                "instance_id": q.instance_id,
                "name": q.name,
                "label": q.label,
                "kind": q.kind,
                "center_m": _list(_center(q.mesh)),
            }
            for q in parts
        ],
    }
    scene = Scene(
        name=NAME,
        objects=objects,
        patches=tuple(patches),
        sources=tuple(sources),
        faults=tuple(truths),
        ambient_temperature_c=ambient_c,
        ambient_humidity=humidity,
        reflected_temperature_c=ambient_c,
        lamp_rgb=(1.0, 1.0, 1.0),
        bounds_m=((0.0, 0.0, 0.0), (L, W, H)),
        metadata=metadata,
    )
    metadata["route_waypoints_m"] = route_waypoints(scene).tolist()
    metadata["capture_poses"] = capture_poses(scene).tolist()
    return scene


def route_waypoints(scene: Scene) -> FloatArray:
    """(K, 3) float64, map frame: floor points (z = 0) of the walking loop through the free
    middle of the room, about ``route_step_m`` apart, first point repeated at the end (TA-Mapping
    Sec. 3.3: Autowalk repeats a recorded route through waypoints, Fig. 4b). The loop passes
    about 1–3 m from the board, radiator, manipulators, display and cabinet."""
    prm = scene.metadata["params"]
    (x0, x1), (y0, y1) = prm["route_x_m"], prm["route_y_m"]
    step = float(prm["route_step_m"])
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]], dtype=np.float64)
    pts = [corners[0]]
    for a, b in itertools.pairwise(corners):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        pts.extend(a + (b - a) * (i / n) for i in range(1, n + 1))
    xy = np.asarray(pts)
    return np.column_stack([xy, np.zeros(len(xy))])


def capture_poses(scene: Scene) -> FloatArray:
    """(K, 4, 4) float64 ``T_map_base`` on the floor (z = 0): at the route point nearest each
    expected finding (alarms and the warning), base_link x axis turned toward it (TA-Mapping
    Sec. 3.3: at chosen localizations the robot "should reach the previously determined pose to
    steer the diagnostic sensors towards the board"). REP 103: x forward, y left, z up."""
    route = route_waypoints(scene)
    out = []
    for f in scene.metadata["expected_findings"]:
        if f["kind"] == "reflection":
            continue
        target = np.asarray(f["position_m"], dtype=np.float64)
        k = int(np.argmin(np.linalg.norm(route[:, :2] - target[:2], axis=1)))
        pos = route[k]
        T = np.eye(4)
        T[:3, :3] = geo.rotation_z(math.atan2(target[1] - pos[1], target[0] - pos[0]))
        T[:3, 3] = pos
        out.append(T)
    return np.asarray(out, dtype=np.float64).reshape(-1, 4, 4)
