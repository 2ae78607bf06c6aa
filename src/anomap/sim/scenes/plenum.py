"""Plenum: the ceiling void above a false ceiling, inspected through an access opening
(STF-Inspector).

The site of the STF-Inspector paper (Sec. 2): an AGV with a telescopic link drives
below a ceiling inspection opening (a removed tile), raises its sensor hub (RealSense L515
colour + depth, Lepton 3.5 thermal, DHT11 temperature/humidity; Table 1) into the void and
captures at several angles of its rotation platform (Sec. 2.1, Table 2). The void holds what
the seed's prompts look for: steel I-beams under the roof slab ("beams"), hot-water, chilled-
water, insulated and sprinkler pipes ("pipes"), rectangular supply/return ducts, a cable tray,
hanger rods and trapeze supports, all above a grid of false-ceiling tiles.

Layout (map frame, metres, z up): the room below has its floor at z = 0; the plenum spans
``x ∈ [0, tiles_x · tile]``, ``y ∈ [0, tiles_y · tile]``; tiles lie at ``tile_z_m``, the slab
soffit at ``slab_soffit_z_m``. Beams run along y, pipes/ducts/tray along x. The layout (which
runs, where, how big) depends only on ``seed``; ``state`` (the inspection index) only changes
the nuisance the change detection must tolerate (ambient ±1 °C, humidity ±5 %, a slight thermal
drift per object), and ``faults`` are applied to the state they are given with (the simulate
engine builds state 0 with no faults, later states with faults; faults in state 0 are applied
if asked). Object instance ids are the same in every state; a foreign object gets the next id.

Faults (seed Sec. 2.2): ``displacement_small`` (10–20 mm) and ``displacement_large`` (40–50 mm)
move a beam, pipe or duct rigidly in a random 3D direction; ``foreign_object`` leaves a steel
bar (the seed's "extra steel bars") or a box on a tile, or hangs a bag under a beam;
``water_leak_partial`` (small droplets on a section: small, mildly cooled patch) and
``water_leak_saturated`` (surface saturation: larger, strongly cooled patch) wet a tile or a
beam. Evaporation cools a wet surface toward the wet-bulb temperature (Stull 2011), the seed's
"varying thermal signatures as the water cooled"; a partial leak may be nearly isothermal (the
seed's failure case, Sec. 3.1). Wet surfaces are darker, and a leak raises the humidity the
DHT11 reads (the seed's ΔH_e cue, Eq. 6).

Each fault is one :class:`FaultTruth`: ``kind`` the fault kind asked for, ``object_id`` the
object moved, wetted or added, ``position`` its bounds centre (displacement, foreign object)
or the patch centre (leak); ``params["class"]`` is the generic class (``displacement``,
``foreign_object``, ``water_leak``) and the rest the exact numbers: ``displacement_m`` [dx,
dy, dz] and ``magnitude_m``; ``object_kind``, ``size_m``, ``resting_on_id``; ``delta_t_c``,
``radius_m``, ``profile``, ``wet_bulb_c``, ``humidity_rise``.

``Scene.metadata`` keys (JSON-ready):

``scene``, ``seed``, ``state``
    name and the arguments of :func:`build`; ``faults``: the fault kinds asked for.
``params``
    ``dataclasses.asdict`` of the :class:`PlenumParams` used.
``nominal_ambient``
    ``{"temperature_c", "humidity"}`` before the per-state nuisance; ``wet_bulb_c`` the
    wet-bulb temperature of this state's ambient air.
``objects``
    one dict per object: ``instance_id``, ``name``, ``label``, ``kind`` (finer class, e.g.
    ``hot_water``, ``chilled_water``, ``supply_air``, ``ceiling_tile``), ``center_m`` (bounds
    centre), ``faulted`` (bool).
``access_opening``
    ``{"tile": [i, j], "center_m": [x, y, z of the tile tops], "size_m": [sx, sy]}``.
``capture_center_m``
    nominal sensor-hub position inside the opening (see :func:`capture_poses`).
``labels``
    the seed's multi-label vector (Sec. 2.2): ``{"structure_deformation": 0|1,
    "water_leakage": 0|1}``; a foreign object counts as structure deformation (Table 3).
``changed_object_ids``
    ids whose geometry, surface or existence differs from the fault-free site.
``route_waypoints_m``, ``capture_poses``
    what :func:`route_waypoints` and :func:`capture_poses` return, as lists.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.air import wet_bulb_c
from anomap.errors import InputError
from anomap.sim import geometry as geo
from anomap.sim.scene import FaultTruth, Material, Scene, SceneObject, SurfacePatch
from anomap.sim.scenes._params import check_faults, resolve_params

FloatArray = NDArray[np.float64]

NAME = "plenum"
FAULT_KINDS: tuple[str, ...] = (
    "displacement_small",
    "displacement_large",
    "foreign_object",
    "water_leak_partial",
    "water_leak_saturated",
)
#: STF-Inspector Sec. 2.1–2.2: the AGV navigates to the inspection opening, stops, raises the hub
#: and captures; it is shifted at random between captures.
DEFAULT_PLATFORM = "stop_and_capture"
#: STF-Inspector Table 1: L515 (colour + depth), Lepton 3.5 (thermal), DHT11 (temperature,
#: humidity).
DEFAULT_SENSORS: tuple[str, ...] = ("rgb", "depth_l515", "thermal_lepton", "env")


# --------------------------------------------------------------------------------------------
# parameters


@dataclass(frozen=True)
class PipeRun:
    """A pipe along x at ``y_m``: outer radius (insulation included) and surface temperature
    relative to the ambient air, °C (positive for heating water, negative for chilled)."""

    name: str
    kind: str
    y_m: float
    radius_m: float
    delta_t_c: float
    material: str = "painted_steel"


@dataclass(frozen=True)
class DuctRun:
    """A rectangular duct along x, centred at ``y_m``, bottom at ``bottom_z_m``."""

    name: str
    kind: str
    y_m: float
    width_m: float
    height_m: float
    bottom_z_m: float
    delta_t_c: float


def _default_pipes() -> tuple[PipeRun, ...]:
    # STF-Inspector names pipes (hot-water pipes, Sec. 1 and [41]) but gives no sizes or
    # temperatures: nearest the opening, DN50 heating pipes (60.3 mm OD) and an insulated
    # heating pipe on one side, a chilled-water pipe in black elastomeric insulation (a dark,
    # light-absorbing surface: the seed's sparse-depth case, Sec. 4) and a sprinkler main on the
    # other, at typical building-service temperatures.
    return (
        PipeRun("hot_water_supply", "hot_water", 3.05, 0.030, 36.0),
        PipeRun("hot_water_return", "hot_water", 2.75, 0.030, 24.0),
        PipeRun("insulated_heating", "insulated", 2.2, 0.060, 4.0, material="pvc_jacket"),
        PipeRun("chilled_water", "chilled_water", 4.75, 0.045, -6.0, material="elastomer_black"),
        PipeRun("sprinkler_main", "sprinkler", 5.05, 0.025, -0.5, material="red_paint"),
    )


def _default_ducts() -> tuple[DuctRun, ...]:
    # Rectangular galvanised ducts (STF-Inspector Sec. 1: "heating, ventilation ducts"): supply air
    # at ~16 °C, return air slightly above the plenum's ambient. They run behind the pipes (seen
    # from the opening), so they do not hide them.
    return (
        DuctRun("return_duct", "return_air", 1.2, 0.50, 0.30, 3.25, 1.0),
        DuctRun("supply_duct", "supply_air", 6.0, 0.60, 0.35, 3.20, -8.0),
    )


@dataclass(frozen=True)
class PlenumParams:
    """Every size and temperature of the plenum. STF-Inspector gives the platform and sensors, not
    the site's dimensions; where a value is not in the seed it is a typical one, said so."""

    tile_size_m: float = 0.6
    """False-ceiling tile edge: the common 600 mm grid (not in the seed)."""
    tiles_x: int = 14
    tiles_y: int = 12
    """Tiles along x and y: an 8.4 x 7.2 m void, within the L515's 4 m optimal range of the
    opening in most directions (STF-Inspector Sec. 2.1)."""
    opening_tile: tuple[int, int] = (7, 6)
    """The removed tile (i along x, j along y): the inspection opening (IOP, Sec. 2.1)."""
    tile_z_m: float = 2.70
    """Underside of the tiles. The platform reaches 2.0–3.75 m (Table 2), so the hub can rise
    well above the tiles."""
    tile_thickness_m: float = 0.02
    slab_soffit_z_m: float = 3.90
    """Underside of the roof/floor slab: a 1.2 m deep void (typical; not in the seed)."""
    slab_thickness_m: float = 0.25
    wall_thickness_m: float = 0.2
    beam_x_m: tuple[float, ...] = (1.2, 3.6, 6.0)
    """Steel beams along y under the slab (STF-Inspector Sec. 2.2: "structural steel elements")."""
    beam_depth_m: float = 0.31
    beam_flange_width_m: float = 0.165
    beam_flange_thickness_m: float = 0.0097
    beam_web_thickness_m: float = 0.0058
    """A W310x39 section (typical)."""
    pipes: tuple[PipeRun, ...] = field(default_factory=_default_pipes)
    pipe_center_z_m: float = 3.45
    """Pipe axes, hung below the beams' bottom flanges."""
    ducts: tuple[DuctRun, ...] = field(default_factory=_default_ducts)
    tray_y_m: float = 6.75
    tray_width_m: float = 0.30
    tray_height_m: float = 0.08
    tray_bottom_z_m: float = 3.50
    tray_sheet_m: float = 0.002
    hanger_x_m: tuple[float, ...] = (2.4, 4.8, 7.2)
    """Hanger rods and trapezes, midway between beams (about every 2.4 m)."""
    hanger_radius_m: float = 0.005
    """M10 threaded rod."""
    strut_m: float = 0.041
    """Trapeze cross-bar: 41 mm strut channel."""
    run_margin_m: float = 0.05
    """Gap between a run's end and the wall."""
    layout_jitter_m: float = 0.08
    """Seed-dependent shift of each run (uniform ±), so seeds give different sites."""
    ambient_temperature_c: float = 24.0
    ambient_humidity: float = 0.55
    """Plenum air (within the DHT11's 0–50 °C, 20–90 % RH, Table 1; not given in the seed)."""
    ambient_jitter_c: float = 1.0
    humidity_jitter: float = 0.05
    """State-to-state nuisance (uniform ±): the seed records T and RH per sample (Eq. 6)."""
    drift_sigma_c: float = 0.2
    """Per-object thermal drift between states (normal σ)."""
    service_coupling: float = 0.3
    """How much of an ambient change a heated/cooled service follows (passive parts: 1)."""
    capture_height_m: float = 3.30
    """Sensor hub height in the opening: 0.58 m above the tiles, below the 3.75 m top of the
    platform's range (Table 2)."""
    capture_yaw_steps: int = 8
    """Angles of the 360° rotation platform (Table 2), one capture at each (Sec. 2.1)."""
    displacement_small_m: tuple[float, float] = (0.010, 0.020)
    displacement_large_m: tuple[float, float] = (0.040, 0.050)
    """STF-Inspector Sec. 2.2: "small displacements of approximately 10 to 20 mm and large
    displacements of approximately 40 to 50 mm"."""
    fault_max_distance_m: float = 3.0
    """Faults are placed within this horizontal distance of the opening (inside the L515's
    optimal 4 m range, Sec. 2.1), tiles at least ``fault_min_distance_m`` away: the level hub
    sees the tile tops from there on (the L515 colour camera's 43° vertical field of view, the
    hub 0.58 m above the tiles)."""
    fault_min_distance_m: float = 1.5
    beam_fault_band_m: float = 0.5
    """Faults on a beam lie within this of the opening's y, in the pipe-free band in front of
    the hub."""
    partial_radius_m: tuple[float, float] = (0.05, 0.10)
    saturated_radius_m: tuple[float, float] = (0.15, 0.25)
    """Wet patch radii: "localized partial wetting, where small droplets covered a specific
    section" vs "complete surface saturation" (Sec. 2.2)."""
    partial_cooling: tuple[float, float] = (0.10, 0.35)
    saturated_cooling: tuple[float, float] = (0.60, 0.90)
    """Fraction of the wet-bulb depression (surface − wet-bulb) a wet patch cools by."""
    partial_humidity_rise: float = 0.02
    saturated_humidity_rise: float = 0.05
    """Rise of the hub's RH reading with a leak (the seed's ΔH_e cue)."""
    partial_alpha: float = 0.5
    saturated_alpha: float = 0.9
    wet_darkening: float = 0.55
    """A wet surface's colour: albedo × this, blended in by the alpha above."""
    steel_bar_length_m: tuple[float, float] = (0.5, 1.0)
    steel_bar_section_m: float = 0.025
    box_size_m: tuple[float, float] = (0.18, 0.35)


# --------------------------------------------------------------------------------------------
# materials

CONCRETE = Material("concrete", (0.55, 0.55, 0.53), "concrete", 0.02, 0.2, 0.94, 0.45)
PAINTED_WALL = Material("painted_block_wall", (0.72, 0.71, 0.68), "painted", 0.05, 0.08, 0.92, 0.6)
TILE = Material("mineral_fibre_tile", (0.86, 0.86, 0.83), "tile", 0.01, 0.12, 0.90, 0.8)
PRIMED_STEEL = Material("primed_steel", (0.42, 0.30, 0.26), "metal", 0.03, 0.1, 0.85, 0.45)
PAINTED_STEEL = Material("painted_steel_pipe", (0.55, 0.56, 0.58), "painted", 0.05, 0.08, 0.90, 0.5)
PVC_JACKET = Material(
    "pvc_jacket", (0.88, 0.88, 0.86), "none", emissivity=0.92, lidar_reflectivity=0.8
)
ELASTOMER = Material(
    "elastomer_black",
    (0.06, 0.06, 0.06),
    "none",
    emissivity=0.93,
    lidar_reflectivity=0.08,
    depth_dropout=0.35,
)
RED_PAINT = Material("red_paint", (0.62, 0.08, 0.06), "painted", 0.05, 0.08, 0.90, 0.4)
GALVANISED = Material(
    "galvanised_steel", (0.70, 0.72, 0.74), "metal", 0.04, 0.12, 0.30, 0.7, depth_dropout=0.1
)
ZINC_ROD = Material("zinc_plated_rod", (0.62, 0.62, 0.64), "metal", 0.01, 0.1, 0.35, 0.6)
CARDBOARD = Material(
    "cardboard", (0.62, 0.47, 0.31), "none", emissivity=0.90, lidar_reflectivity=0.6
)
BAR_STEEL = Material("black_steel_bar", (0.25, 0.25, 0.26), "metal", 0.02, 0.1, 0.80, 0.35)

_PIPE_MATERIALS = {
    "painted_steel": PAINTED_STEEL,
    "pvc_jacket": PVC_JACKET,
    "elastomer_black": ELASTOMER,
    "red_paint": RED_PAINT,
}


# --------------------------------------------------------------------------------------------
# helpers


@dataclass
class _Part:
    """An object while the scene is assembled (mutable; becomes a SceneObject at the end)."""

    instance_id: int
    name: str
    label: str
    kind: str
    mesh: geo.Mesh
    material: Material
    offset_c: float  # nominal temperature above ambient
    service: bool = False  # heated/cooled: follows ambient changes only partly
    info: dict[str, Any] = field(default_factory=dict)
    faulted: bool = False


def _unit_vector(rng: np.random.Generator) -> FloatArray:
    v = rng.normal(size=3)
    return np.asarray(v / np.linalg.norm(v), dtype=np.float64)


def _center(mesh: geo.Mesh) -> FloatArray:
    v = mesh[0]
    return np.asarray((v.min(axis=0) + v.max(axis=0)) / 2.0)


def _xyz(a: Any) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in np.asarray(a, dtype=np.float64).ravel())
    return x, y, z


def _list(a: Any) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=np.float64).ravel()]


def _resolve_params(params: PlenumParams | Mapping[str, Any] | None) -> PlenumParams:
    convert = {
        "pipes": lambda v: tuple(x if isinstance(x, PipeRun) else PipeRun(**x) for x in v),
        "ducts": lambda v: tuple(x if isinstance(x, DuctRun) else DuctRun(**x) for x in v),
    }
    return resolve_params(PlenumParams, params, scene=NAME, convert=convert)


def _check_faults(faults: Sequence[str]) -> None:
    check_faults(faults, FAULT_KINDS, scene=NAME)


# --------------------------------------------------------------------------------------------
# layout (depends on the seed only)


def _layout(seed: int, p: PlenumParams) -> list[_Part]:
    rng = np.random.default_rng(seed)
    parts: list[_Part] = []

    def add(
        name: str,
        label: str,
        kind: str,
        mesh: geo.Mesh,
        material: Material,
        offset_c: float,
        *,
        service: bool = False,
        **info: Any,
    ) -> _Part:
        part = _Part(len(parts) + 1, name, label, kind, mesh, material, offset_c, service, info)
        parts.append(part)
        return part

    def jitter() -> float:
        return float(rng.uniform(-p.layout_jitter_m, p.layout_jitter_m))

    sx, sy = p.tiles_x * p.tile_size_m, p.tiles_y * p.tile_size_m
    z_soffit = p.slab_soffit_z_m
    w = p.wall_thickness_m

    # envelope: floor of the room below, the slab above, four walls from floor to slab
    add(
        "floor",
        "floor",
        "floor",
        geo.box((sx / 2, sy / 2, -0.1), (sx + 2 * w, sy + 2 * w, 0.2)),
        CONCRETE,
        0.0,
    )
    add(
        "slab",
        "slab",
        "slab",
        geo.box(
            (sx / 2, sy / 2, z_soffit + p.slab_thickness_m / 2),
            (sx + 2 * w, sy + 2 * w, p.slab_thickness_m),
        ),
        CONCRETE,
        -0.5,
    )
    walls = {
        "wall_south": ((sx / 2, -w / 2), (sx + 2 * w, w)),
        "wall_north": ((sx / 2, sy + w / 2), (sx + 2 * w, w)),
        "wall_west": ((-w / 2, sy / 2), (w, sy)),
        "wall_east": ((sx + w / 2, sy / 2), (w, sy)),
    }
    for name, ((cx, cy), (wx, wy)) in walls.items():
        add(
            name,
            "wall",
            "wall",
            geo.box((cx, cy, z_soffit / 2), (wx, wy, z_soffit)),
            PAINTED_WALL,
            0.0,
        )

    # false-ceiling tiles, the opening left out
    for j in range(p.tiles_y):
        for i in range(p.tiles_x):
            if (i, j) == tuple(p.opening_tile):
                continue
            c = (
                (i + 0.5) * p.tile_size_m,
                (j + 0.5) * p.tile_size_m,
                p.tile_z_m + p.tile_thickness_m / 2,
            )
            mesh = geo.box(c, (p.tile_size_m, p.tile_size_m, p.tile_thickness_m))
            add(
                f"tile_{i:02d}_{j:02d}",
                "ceiling_tile",
                "ceiling_tile",
                mesh,
                TILE,
                0.3,
                tile=(i, j),
            )

    # beams along y, top flange against the slab
    z_beam = z_soffit - p.beam_depth_m / 2
    for k, bx in enumerate(p.beam_x_m):
        x = bx + jitter()
        mesh = geo.i_beam(
            (x, 0.0, z_beam),
            (x, sy, z_beam),
            depth_m=p.beam_depth_m,
            flange_width_m=p.beam_flange_width_m,
            flange_thickness_m=p.beam_flange_thickness_m,
            web_thickness_m=p.beam_web_thickness_m,
        )
        add(f"beam_{k}", "beam", "steel_i_beam", mesh, PRIMED_STEEL, -0.3, axis="y", x_m=x)

    x0, x1 = p.run_margin_m, sx - p.run_margin_m
    hangers_x = [hx + jitter() for hx in p.hanger_x_m]

    # pipes along x, each on rods from the slab
    for run in p.pipes:
        y = run.y_m + jitter()
        zc = p.pipe_center_z_m + jitter() / 2
        mesh = geo.cylinder((x0, y, zc), (x1, y, zc), run.radius_m, segments=24)
        service = abs(run.delta_t_c) > 3.0
        add(
            run.name,
            "pipe",
            run.kind,
            mesh,
            _PIPE_MATERIALS[run.material],
            run.delta_t_c,
            service=service,
            axis="x",
            y_m=y,
            z_m=zc,
            radius_m=run.radius_m,
        )
        rods = [
            geo.cylinder(
                (hx, y, zc + run.radius_m), (hx, y, z_soffit), p.hanger_radius_m, segments=8
            )
            for hx in hangers_x
        ]
        add(f"hangers_{run.name}", "hanger", "hanger_rod", geo.merge(rods), ZINC_ROD, 0.0)

    # ducts along x on trapezes (a strut cross-bar under the duct, a rod at each end)
    for duct in p.ducts:
        y = duct.y_m + jitter()
        zb = duct.bottom_z_m
        c = ((x0 + x1) / 2, y, zb + duct.height_m / 2)
        add(
            duct.name,
            "duct",
            duct.kind,
            geo.box(c, (x1 - x0, duct.width_m, duct.height_m)),
            GALVANISED,
            duct.delta_t_c,
            service=abs(duct.delta_t_c) > 3.0,
            axis="x",
            y_m=y,
            width_m=duct.width_m,
            height_m=duct.height_m,
            bottom_z_m=zb,
        )
        add(
            f"trapezes_{duct.name}",
            "support",
            "trapeze",
            _trapezes(hangers_x, y, duct.width_m + 0.2, zb, z_soffit, p),
            GALVANISED,
            0.0,
        )

    # cable tray along x (a U channel), on trapezes
    y = p.tray_y_m + jitter()
    add(
        "cable_tray",
        "cable_tray",
        "cable_tray",
        _u_channel(x0, x1, y, p.tray_width_m, p.tray_height_m, p.tray_bottom_z_m, p.tray_sheet_m),
        GALVANISED,
        1.0,
        axis="x",
        y_m=y,
    )
    add(
        "trapezes_cable_tray",
        "support",
        "trapeze",
        _trapezes(hangers_x, y, p.tray_width_m + 0.15, p.tray_bottom_z_m, z_soffit, p),
        GALVANISED,
        0.0,
    )
    return parts


def _trapezes(
    xs: Sequence[float], y: float, span_m: float, top_z: float, z_soffit: float, p: PlenumParams
) -> geo.Mesh:
    """Trapeze hangers at ``xs``: a strut bar (top at ``top_z``) across y, a rod at each end."""
    parts: list[geo.Mesh] = []
    s = p.strut_m
    for x in xs:
        parts.append(geo.box((x, y, top_z - s / 2), (s, span_m, s)))
        for side in (-1.0, 1.0):
            yr = y + side * (span_m / 2 - 0.03)
            parts.append(
                geo.cylinder((x, yr, top_z), (x, yr, z_soffit), p.hanger_radius_m, segments=8)
            )
    return geo.merge(parts)


def _u_channel(
    x0: float, x1: float, y: float, width: float, height: float, bottom_z: float, t: float
) -> geo.Mesh:
    """A cable tray: a bottom sheet and two side sheets, open at the top, along x."""
    xc, length = (x0 + x1) / 2, x1 - x0
    return geo.merge(
        [
            geo.box((xc, y, bottom_z + t / 2), (length, width, t)),
            geo.box((xc, y - width / 2 + t / 2, bottom_z + height / 2), (length, t, height)),
            geo.box((xc, y + width / 2 - t / 2, bottom_z + height / 2), (length, t, height)),
        ]
    )


# --------------------------------------------------------------------------------------------
# faults


@dataclass
class _Faults:
    parts: list[_Part]
    temps: dict[int, float]
    patches: list[SurfacePatch] = field(default_factory=list)
    truths: list[FaultTruth] = field(default_factory=list)
    used: set[int] = field(default_factory=set)
    humidity_rise: float = 0.0


def _opening_center(p: PlenumParams) -> FloatArray:
    i, j = p.opening_tile
    z = p.tile_z_m + p.tile_thickness_m
    return np.array([(i + 0.5) * p.tile_size_m, (j + 0.5) * p.tile_size_m, z])


def _horizontal_distance(part: _Part, xy: FloatArray) -> float:
    """Distance in the xy plane from ``xy`` to the part's bounding rectangle."""
    lo, hi = part.mesh[0].min(axis=0)[:2], part.mesh[0].max(axis=0)[:2]
    d = np.maximum(np.maximum(lo - xy, xy - hi), 0.0)
    return float(np.linalg.norm(d))


def _candidates(
    f: _Faults, labels: Sequence[str], p: PlenumParams, *, min_m: float = 0.0
) -> list[_Part]:
    xy = _opening_center(p)[:2]
    return [
        q
        for q in f.parts
        if q.label in labels
        and q.instance_id not in f.used
        and min_m <= _horizontal_distance(q, xy) <= p.fault_max_distance_m
    ]


#: Parts of the default layout that no capture from the inspection opening sees: the sprinkler
#: main runs right behind the chilled-water pipe at the same height (0.3 m further), so a
#: displacement of it is a label no camera can support (docs/change-data.md, unseen faults).
HIDDEN_FROM_OPENING: frozenset[str] = frozenset({"sprinkler_main"})


def _pick(rng: np.random.Generator, options: list[_Part], kind: str) -> _Part:
    if not options:
        msg = f"no object left for fault {kind!r} in scene {NAME!r}: ask for fewer faults"
        raise InputError(msg)
    choice = options[int(rng.integers(len(options)))]
    if choice.name in HIDDEN_FROM_OPENING:
        # draw again among the visible ones; only a scene that drew a hidden part draws
        # more, so every other scene (and its random stream) stays as it was
        visible = [q for q in options if q.name not in HIDDEN_FROM_OPENING]
        if visible:
            choice = visible[int(rng.integers(len(visible)))]
    return choice


def _apply_displacement(
    f: _Faults, kind: str, rng: np.random.Generator, fault_id: int, p: PlenumParams
) -> None:
    target = _pick(rng, _candidates(f, ("beam", "pipe", "duct"), p), kind)
    lo, hi = p.displacement_small_m if kind == "displacement_small" else p.displacement_large_m
    magnitude = float(rng.uniform(lo, hi))
    d = magnitude * _unit_vector(rng)
    v, tri = target.mesh
    target.mesh = (v + d, tri)
    target.faulted = True
    f.used.add(target.instance_id)
    f.truths.append(
        FaultTruth(
            fault_id,
            kind,
            target.instance_id,
            _xyz(_center(target.mesh)),
            {
                "class": "displacement",
                "severity": kind.removeprefix("displacement_"),
                "displacement_m": _list(d),
                "magnitude_m": magnitude,
                "object_label": target.label,
                "object_name": target.name,
            },
        )
    )


def _apply_foreign_object(
    f: _Faults, rng: np.random.Generator, fault_id: int, p: PlenumParams, ambient_c: float
) -> None:
    tiles = _candidates(f, ("ceiling_tile",), p, min_m=p.fault_min_distance_m)
    beams = _candidates(f, ("beam",), p)
    on_beam = bool(beams) and rng.uniform() < 0.3
    host = _pick(rng, beams if on_beam else tiles, "foreign_object")
    s = p.steel_bar_section_m
    new_id = max(q.instance_id for q in f.parts) + 1
    if on_beam:
        # a bag hung under the bottom flange (what rests on a flange is hidden from below)
        size = _list(rng.uniform(*p.box_size_m, 3))
        x = float(host.info["x_m"])
        y = float(_opening_center(p)[1] + rng.uniform(-p.beam_fault_band_m, p.beam_fault_band_m))
        z = p.slab_soffit_z_m - p.beam_depth_m - size[2] / 2
        mesh = geo.box((x, y, z), size)
        obj_kind, material = "bag", CARDBOARD
    else:
        lo, hi = host.mesh[0].min(axis=0), host.mesh[0].max(axis=0)
        z_top = float(hi[2])
        cx, cy = (lo[:2] + hi[:2]) / 2 + rng.uniform(-0.1, 0.1, 2)
        if rng.uniform() < 0.5:
            length = float(rng.uniform(*p.steel_bar_length_m))
            R = geo.rotation_z(float(rng.uniform(0.0, math.pi)))
            mesh = geo.box((cx, cy, z_top + s / 2), (length, s, s), R=R)
            size = [length, s, s]
            obj_kind, material = "steel_bar", BAR_STEEL
        else:
            size = _list(rng.uniform(*p.box_size_m, 3))
            R = geo.rotation_z(float(rng.uniform(0.0, math.pi / 2)))
            mesh = geo.box((cx, cy, z_top + size[2] / 2), size, R=R)
            obj_kind, material = "box", CARDBOARD
    part = _Part(
        new_id, f"foreign_{obj_kind}_{fault_id}", "foreign_object", obj_kind, mesh, material, 0.0
    )
    part.faulted = True
    f.parts.append(part)
    f.temps[new_id] = ambient_c  # left there a while: at the air's temperature
    f.used.update({host.instance_id, new_id})
    f.truths.append(
        FaultTruth(
            fault_id,
            "foreign_object",
            new_id,
            _xyz(_center(mesh)),
            {
                "class": "foreign_object",
                "object_kind": obj_kind,
                "size_m": size,
                "resting_on_id": host.instance_id,
                "resting_on_label": host.label,
                "hung_below": on_beam,
            },
        )
    )


def _apply_water_leak(
    f: _Faults,
    kind: str,
    rng: np.random.Generator,
    fault_id: int,
    p: PlenumParams,
    env: dict[str, float],
) -> None:
    saturated = kind == "water_leak_saturated"
    tiles = _candidates(f, ("ceiling_tile",), p, min_m=p.fault_min_distance_m)
    beams = _candidates(f, ("beam",), p)
    on_beam = bool(beams) and rng.uniform() < 0.3
    host = _pick(rng, beams if on_beam else tiles, kind)
    radius = float(rng.uniform(*(p.saturated_radius_m if saturated else p.partial_radius_m)))
    if on_beam:
        # water run down the web onto the bottom flange, wetting its underside (seen from below)
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        x = float(host.info["x_m"]) + side * p.beam_flange_width_m / 4
        y = float(_opening_center(p)[1] + rng.uniform(-p.beam_fault_band_m, p.beam_fault_band_m))
        z = p.slab_soffit_z_m - p.beam_depth_m
        center = np.array([x, y, z])
    else:
        lo, hi = host.mesh[0].min(axis=0), host.mesh[0].max(axis=0)
        margin = min(radius, p.tile_size_m / 2 - 0.05)
        xy = rng.uniform(lo[:2] + margin, hi[:2] - margin)
        center = np.array([xy[0], xy[1], hi[2]])
    surface_c = f.temps[host.instance_id]
    depression = max(surface_c - env["wet_bulb_c"], 0.0)
    fraction = float(rng.uniform(*(p.saturated_cooling if saturated else p.partial_cooling)))
    delta_t = -fraction * depression
    alpha = p.saturated_alpha if saturated else p.partial_alpha
    rgb = _xyz(np.asarray(host.material.albedo_rgb) * p.wet_darkening)
    profile: Literal["uniform", "gaussian"] = "uniform" if saturated else "gaussian"
    f.patches.append(
        SurfacePatch(
            host.instance_id,
            "disk",
            center=_xyz(center),
            radius_m=radius,
            delta_t_c=delta_t,
            profile=profile,
            rgb=rgb,
            rgb_alpha=alpha,
            label="water_leak",
        )
    )
    rise = p.saturated_humidity_rise if saturated else p.partial_humidity_rise
    f.humidity_rise += rise
    host.faulted = True
    f.used.add(host.instance_id)
    f.truths.append(
        FaultTruth(
            fault_id,
            kind,
            host.instance_id,
            _xyz(center),
            {
                "class": "water_leak",
                "wetting": "saturated" if saturated else "partial",
                "delta_t_c": delta_t,
                "radius_m": radius,
                "profile": profile,
                "cooling_fraction": fraction,
                "wet_bulb_c": env["wet_bulb_c"],
                "humidity_rise": rise,
                "object_label": host.label,
                "object_name": host.name,
            },
        )
    )


# --------------------------------------------------------------------------------------------
# the builder


def build(
    *,
    seed: int = 0,
    faults: Sequence[str] = (),
    state: int = 0,
    params: PlenumParams | Mapping[str, Any] | None = None,
) -> Scene:
    """The plenum of ``seed`` at inspection ``state`` with ``faults`` (kinds from
    :data:`FAULT_KINDS`, repeats allowed, each on a different object) applied.

    Deterministic: the layout from ``np.random.default_rng(seed)``, the state's nuisance from
    ``default_rng([seed, state])``, fault k from ``default_rng([seed, state, 1, k])``.
    Raises InputError for an unknown fault kind or when no object is left for a fault.
    """
    p = _resolve_params(params)
    _check_faults(faults)
    parts = _layout(seed, p)

    # the state's ambient air and per-object drift
    srng = np.random.default_rng([seed, state])
    d_ambient = float(srng.uniform(-p.ambient_jitter_c, p.ambient_jitter_c))
    d_humidity = float(srng.uniform(-p.humidity_jitter, p.humidity_jitter))
    drift = srng.normal(0.0, p.drift_sigma_c, len(parts))
    ambient_c = p.ambient_temperature_c + d_ambient
    humidity = float(np.clip(p.ambient_humidity + d_humidity, 0.05, 0.99))
    temps = {
        q.instance_id: p.ambient_temperature_c
        + q.offset_c
        + (p.service_coupling if q.service else 1.0) * d_ambient
        + float(dq)
        for q, dq in zip(parts, drift, strict=True)
    }
    env = {
        "ambient_c": ambient_c,
        "humidity": humidity,
        "wet_bulb_c": wet_bulb_c(ambient_c, humidity),
    }

    # faults, each from its own stream
    f = _Faults(parts, temps)
    for k, kind in enumerate(faults):
        frng = np.random.default_rng([seed, state, 1, k])
        fault_id = k + 1
        if kind.startswith("displacement"):
            _apply_displacement(f, kind, frng, fault_id, p)
        elif kind == "foreign_object":
            _apply_foreign_object(f, frng, fault_id, p, ambient_c)
        else:
            _apply_water_leak(f, kind, frng, fault_id, p, env)

    objects = tuple(
        SceneObject(
            q.instance_id,
            q.name,
            q.label,
            np.ascontiguousarray(q.mesh[0], dtype=np.float64),
            np.ascontiguousarray(q.mesh[1], dtype=np.int32),
            q.material,
            float(temps[q.instance_id]),
        )
        for q in parts
    )

    humidity_read = float(np.clip(humidity + f.humidity_rise, 0.05, 0.99))
    sx, sy = p.tiles_x * p.tile_size_m, p.tiles_y * p.tile_size_m
    opening = _opening_center(p)
    kinds = {t.params["class"] for t in f.truths}
    metadata: dict[str, Any] = {
        "scene": NAME,
        "seed": int(seed),
        "state": int(state),
        "faults": list(faults),
        "params": dataclasses.asdict(p),
        "nominal_ambient": {
            "temperature_c": p.ambient_temperature_c,
            "humidity": p.ambient_humidity,
        },
        "wet_bulb_c": env["wet_bulb_c"],
        "objects": [
            {
                "instance_id": q.instance_id,
                "name": q.name,
                "label": q.label,
                "kind": q.kind,
                "center_m": _list(_center(q.mesh)),
                "faulted": q.faulted,
            }
            for q in parts
        ],
        "access_opening": {
            "tile": list(p.opening_tile),
            "center_m": _list(opening),
            "size_m": [p.tile_size_m, p.tile_size_m],
        },
        "capture_center_m": [float(opening[0]), float(opening[1]), p.capture_height_m],
        "labels": {
            "structure_deformation": int(bool(kinds & {"displacement", "foreign_object"})),
            "water_leakage": int("water_leak" in kinds),
        },
        "changed_object_ids": sorted(q.instance_id for q in parts if q.faulted),
    }
    scene = Scene(
        name=NAME,
        objects=objects,
        patches=tuple(f.patches),
        faults=tuple(f.truths),
        ambient_temperature_c=ambient_c,
        ambient_humidity=humidity_read,
        reflected_temperature_c=ambient_c,
        lamp_rgb=(1.0, 1.0, 1.0),  # the hub's 5 W LED, the only light (Sec. 2.1)
        bounds_m=((0.3, 0.3, 0.0), (sx - 0.3, sy - 0.3, 3.75)),
        metadata=metadata,
    )
    metadata["route_waypoints_m"] = route_waypoints(scene).tolist()
    metadata["capture_poses"] = capture_poses(scene).tolist()
    return scene


def route_waypoints(scene: Scene) -> FloatArray:
    """(1, 3) float64, map frame: the capture point for ``stop_and_capture``, the sensor hub's
    nominal position raised into the opening (x, y of the opening's centre, z the hub height).
    The platform adds its random shifts between captures (STF-Inspector Sec. 2.2)."""
    return np.asarray([scene.metadata["capture_center_m"]], dtype=np.float64)


def capture_poses(scene: Scene) -> FloatArray:
    """(K, 4, 4) float64 ``T_map_hub``: the sensor hub at the capture point, turned by the
    rotation platform through ``capture_yaw_steps`` equal angles (STF-Inspector Table 2: 360°;
    Sec. 2.1: a dwell "at each angle"). Hub frame REP 103: x forward (the cameras' viewing
    direction), y left, z up; the hub is level."""
    center = np.asarray(scene.metadata["capture_center_m"], dtype=np.float64)
    steps = int(scene.metadata["params"]["capture_yaw_steps"])
    poses = np.repeat(np.eye(4)[None], steps, axis=0)
    for k in range(steps):
        poses[k, :3, :3] = geo.rotation_z(2.0 * math.pi * k / steps)
        poses[k, :3, 3] = center
    return poses
