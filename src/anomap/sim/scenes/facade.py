"""Facade: an insulated building envelope heated from inside, with subsurface defects of known
outline (IR-SfM).

The site of the IR-SfM paper (Sec. 3.1), built full size: a three-storey building
"coated with a 2.5·10⁻² m thick insulation material with thermal conductivity k equal to
0.025 W m⁻¹ K⁻¹", with defects "simulating water infiltration (top story), lack of insulation
(middle story), and reduced thickness of the insulation material (bottom story)", uninsulated
windows, "gaps underneath the roof, and thermal bridges", "heated from the inside using an
electric heater" (the heater's "thermal shadow" shows on the first storey, Sec. 4.1). The seed's
laboratory model is scaled by :attr:`FacadeParams.model_scale` (10: its defects of Table 2,
300, 100, 9 and 100 cm², become 3.0, 1.0, 0.09 and 1.0 m² here); the insulation's thickness
and conductivity are the seed's (heat flows through the thickness, which is not scaled).

Layout (map frame, metres, z up, ground at z = 0): a rectangular footprint ``W_A × W_B``
(drawn from the seed) with its street corner at the origin. Wall ``A`` (the street front) lies
in the plane y = 0 and faces −y, wall ``B`` lies in x = 0 and faces −x; walls ``C`` and ``D``
close the envelope (plain render, no windows), a flat roof slab with an overhang closes the
top. A and B carry windows (glass recessed by ``reveal_depth_m``, frame and sill); a plinth band
of brick runs round the foot of every wall. Each wall is a single outward-facing surface (the
envelope is closed, the inside is never seen); a wall's local coordinates are ``s`` along its
direction ``u`` from its origin and ``z`` up, its outward normal is ``u × ẑ``.

Thermal model: steady one-dimensional conduction through the envelope (EN ISO 6946 series
resistances), so the outer surface sits at ``T_out + (T_in − T_out) · R_se / R_tot``. Every
temperature contrast follows from the resistances: missing insulation (R_ins = 0), reduced
thickness (R_ins × ``reduced_thickness_fraction``), water infiltration (wet insulation, its
conductivity × ``wet_conductivity_factor``), the slab-edge thermal bridges and the roof gap
(part of the insulation), the windows (U-values) and the heater (a warmer inside locally). All
defects are *warmer* outside, as the seed reports for its active (heated-from-inside) test: "damages
in active IRT applications have higher temperature compared to their surroundings" (Sec. 3.2),
and the water infiltration shows as an orange/yellow warm spot (Sec. 4.1–4.2; spot temperature
~45 °C indoors, 25.3 °C outdoors); a wet defect heats up, it does not cool, in the seed.
With the defaults (21 °C inside, 0 °C outside, calm) the contrasts are ~3.0 °C (missing),
~2.0 °C (water), ~1.3 °C (reduced thickness), ~0.7 °C (thermal bridges), ~1.0 °C (heater):
the seed's range ("can be lower than 1.0 °C", Sec. 2.1; a 2.5 °C sliding window, Sec. 3.2).

Defects are polygon :class:`SurfacePatch` es on the outer surface of wall A or B with
``delta_t_c`` from the model and a soft edge ``defect_edge_m`` (lateral heat diffusion over the
depth of the insulation, centred on the outline so the half-contrast contour is the outline).
They do not show in visible light (subsurface; ``rgb`` is None). Each has a :class:`Defect`
whose ``outline`` is exactly the patch polygon (counter-clockwise seen from outside) and whose
``area_m2`` is its area (``width_m`` / ``length_m``: its horizontal / vertical extent). This is a
defect-finding scene, not a change scene: every state holds
the seed's four defects of Table 2 (the *baseline* defects: water infiltration on the top
storey, a large and a small lack of insulation on the middle storey, a reduced thickness on the
bottom storey, all on wall A; ``extra["baseline"]`` True, no FaultTruth). Each entry of
``faults`` adds one more defect of that kind (a FaultTruth and a Defect), anywhere on wall A or
B, with an area drawn log-uniform from the seed's range (Table 2, 9–300 cm², scaled):
insulation defects are rectangles (boards), water infiltrations irregular blobs, taller than
wide; a drawn defect too large for any free place is shrunk by steps of 0.9 until it fits (the
Defect records what was placed). Fault k of a kind comes from its own random stream
(``[seed, 2, kind, k]``), independent of ``state``, so a fault asked for again in a later state
is the same defect; faults are placed in the order of :data:`FAULT_KINDS`, each avoiding
everything placed before it.

``state`` changes only the nuisance: the outside air (±``outside_jitter_c``) and humidity, and
with them every surface temperature; the layout and the defects' outlines depend only on
``seed``.

``Scene.metadata`` keys (JSON-ready):

``scene``, ``seed``, ``state``, ``faults``
    name and the arguments of :func:`build` (``faults`` as a list).
``params``
    ``dataclasses.asdict`` of the :class:`FacadeParams` used.
``building``
    ``{"size_m": [W_A, W_B, wall height], "n_storeys", "storey_height_m", "plinth_height_m"}``.
``walls``
    per wall name (``A``..``D``): ``{"instance_id", "origin_m", "u", "normal", "length_m",
    "height_m", "windows": [[s0, s1, z0, z1], ...]}`` (the openings in wall coordinates).
``thermal``
    ``{"inside_temperature_c", "outside_temperature_c", "wall_surface_temperature_c",
    "delta_t_c": {kind: contrast}, "u_wall_w_m2k"}`` of this state.
``objects``
    one dict per object: ``instance_id``, ``name``, ``label``, ``center_m``.
``changed_object_ids``
    ids of the walls a fault added a defect to.
``route``
    ``{"standoff_m", "camera_height_m", "camera_pitch_deg", "facade_side": "left"}`` (see
    :func:`route_waypoints`).
``route_waypoints_m``
    what :func:`route_waypoints` returns, as a list.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap.errors import InputError
from anomap.sim import geometry as geo
from anomap.sim.scene import Defect, FaultTruth, Material, Scene, SceneObject, SurfacePatch
from anomap.sim.scenes._params import check_faults, resolve_params

FloatArray = NDArray[np.float64]

NAME = "facade"
FAULT_KINDS: tuple[str, ...] = ("water_infiltration", "missing_insulation", "reduced_thickness")
#: IR-SfM Sec. 3.1/4.1: the first test moves a hand-held IR camera round the building on a
#: spiral; full size, an inspector walks round the street corner (``drone_lawnmower`` is a nadir
#: survey, not a facade survey).
DEFAULT_PLATFORM = "handheld_walk"
#: IR-SfM Sec. 3.1: Zenmuse XT2, 640 × 512 thermal (45° × 37°, NETD 50 mK) with a visible
#: camera; Fig. 7: the temperature matrix uses the ambient temperature (``env``).
DEFAULT_SENSORS: tuple[str, ...] = ("thermal_640x512", "rgb", "imu", "env")

Storey = Literal["bottom", "middle", "top"]


@dataclass(frozen=True)
class FacadeParams:
    """Every size and temperature of the facade; defaults cite IR-SfM (Puliti et al. 2021)."""

    # -- building (layout; drawn ranges use the seed's random stream) ----------------------------
    n_storeys: int = 3
    """IR-SfM Sec. 3.1: "a three-story scaled building"."""
    storey_height_m: float = 3.0
    """A full-size storey (the seed's scaled model × ``model_scale``)."""
    model_scale: float = 10.0
    """Linear scale from the seed's laboratory model to this building (its Table 2 areas × 100).
    The seed gives no storey height in text; 10 makes its 10 × 10 cm defect a 1 × 1 m board."""
    front_length_range_m: tuple[float, float] = (11.0, 14.0)
    """Length of wall A (drawn)."""
    side_length_range_m: tuple[float, float] = (7.0, 9.0)
    """Length of wall B (drawn)."""
    plinth_height_m: float = 0.5
    roof_thickness_m: float = 0.3
    roof_overhang_m: float = 0.4
    window_spacing_m: float = 4.0
    """Centre-to-centre spacing of the windows of A and B (their number: length // spacing)."""
    window_width_m: float = 1.2
    window_height_m: float = 1.4
    window_sill_height_m: float = 0.9
    """Sill above the storey's floor."""
    reveal_depth_m: float = 0.15
    frame_width_m: float = 0.07
    frame_depth_m: float = 0.06
    sill_projection_m: float = 0.05
    sill_thickness_m: float = 0.04

    # -- envelope and climate (thermal model) ----------------------------------------------------
    inside_temperature_c: float = 21.0
    """Heated from inside (IR-SfM Sec. 3.1: a heater simulates the HVAC system)."""
    outside_temperature_c: float = 0.0
    """Winter (IR-SfM Sec. 2.1: inspect when the temperature difference is largest, in winter,
    on a cloudy windless day, at dusk or dawn)."""
    outside_jitter_c: float = 1.0
    """Nuisance per (seed, state): the outside air varies by ± this."""
    ambient_humidity: float = 0.8
    humidity_jitter: float = 0.05
    sky_depression_c: float = 3.0
    """Reflected (apparent sky and surroundings) temperature below the air: an overcast sky."""
    insulation_thickness_m: float = 0.025
    """IR-SfM Sec. 3.1: "2.5·10⁻² m thick insulation"."""
    insulation_conductivity_w_mk: float = 0.025
    """IR-SfM Sec. 3.1: "thermal conductivity k equal to 0.025 W m⁻¹ K⁻¹"."""
    masonry_resistance_m2k_w: float = 0.25
    """The wall behind the insulation (about 0.2 m of brick masonry; not in the seed)."""
    inside_surface_resistance_m2k_w: float = 0.13
    """EN ISO 6946, horizontal heat flow."""
    outside_surface_resistance_m2k_w: float = 0.10
    """Calm air (h ≈ 10 W m⁻² K⁻¹: convection + radiation), the seed's windless inspection day;
    EN ISO 6946's 0.04 is for 4 m/s wind."""
    window_u_w_m2k: float = 2.8
    """IR-SfM Sec. 3.1: "uninsulated windows" (plain double glazing)."""
    frame_u_w_m2k: float = 1.8

    # -- defects -----------------------------------------------------------------------------
    baseline_defects: tuple[tuple[str, float, Storey], ...] = (
        ("water_infiltration", 300e-4, "top"),
        ("missing_insulation", 100e-4, "middle"),
        ("missing_insulation", 9e-4, "middle"),
        ("reduced_thickness", 100e-4, "bottom"),
    )
    """(kind, area of the paper's model in m², storey): IR-SfM Table 2 (water infiltration 300,
    lack of insulation large 100 and small 9, reduced thickness 100 cm²) and Sec. 3.1 (storeys);
    scaled by ``model_scale²``. The water infiltration is "rectangular-shaped" (Sec. 4.1), 4:3
    wide; the others are square."""
    fault_area_range_m2: tuple[float, float] = (9e-4, 300e-4)
    """Area of an added defect on the seed's model (m², log-uniform; Table 2's range), scaled."""
    fault_aspect_range: tuple[float, float] = (0.5, 2.0)
    """Width / height of an added insulation defect (log-uniform)."""
    water_aspect: float = 0.75
    """Width / height of an added water infiltration (it runs down)."""
    water_irregularity: float = 0.2
    reduced_thickness_fraction: float = 0.3
    """Insulation left where it is thinner (the seed gives no value)."""
    wet_conductivity_factor: float = 8.0
    """Conductivity of wet insulation / dry (the seed gives no value; wet mineral insulation
    conducts several times more)."""
    defect_edge_m: float = 0.03
    """Soft edge of a defect's thermal footprint: lateral diffusion over the depth of the
    insulation (seed: 0.025 m) and the render."""
    defect_clearance_m: float = 0.1
    """Least gap between a defect (its soft edge included) and any opening, strip or defect."""
    thermal_bridge_height_m: float = 0.3
    """Slab-edge thermal bridges between storeys (IR-SfM Sec. 4.1: "thermal bridges between
    stories ... are visible"): strips of this height at each floor."""
    thermal_bridge_insulation_fraction: float = 0.5
    roof_gap_height_m: float = 0.15
    """IR-SfM Sec. 3.1/4.1: "gaps underneath the roof" cast a thermal shadow."""
    roof_gap_insulation_fraction: float = 0.3
    heater_radius_m: float = 0.6
    """IR-SfM Sec. 4.1: "the heater's thermal shadow" on the first storey (a Gaussian disk)."""
    heater_excess_c: float = 15.0
    """The air at the heater is this much warmer than the room."""

    # -- route -------------------------------------------------------------------------------
    route_standoff_m: float = 12.0
    """Distance of the walk from the facade: the seed's ~1 m spiral radius (Sec. 3.1) ×
    ``model_scale``, enough for a 37° vertical field of view to hold all storeys."""
    route_overrun_m: float = 2.0
    """The walk starts and ends this far past the building's ends."""
    route_spacing_m: float = 1.0
    camera_height_m: float = 1.4
    """A hand-held camera at chest height (PlatformConfig.walk_height_m)."""


# --------------------------------------------------------------------------------------------
# materials

RENDER = Material("mineral_render", (0.84, 0.79, 0.69), "concrete", 0.02, 0.3, 0.93, 0.6)
BRICK = Material("brick_plinth", (0.55, 0.30, 0.22), "brick", 0.25, 0.25, 0.93, 0.45)
GLASS = Material("float_glass", (0.12, 0.15, 0.18), "none", 0.05, 0.0, 0.84, 0.05, 0.9)
FRAME = Material("white_pvc_frame", (0.9, 0.9, 0.88), "painted", 0.05, 0.05, 0.92, 0.7)
ROOF = Material("roof_membrane", (0.2, 0.2, 0.21), "concrete", 0.01, 0.15, 0.92, 0.2)
PAVING = Material("asphalt", (0.23, 0.23, 0.24), "concrete", 0.03, 0.3, 0.95, 0.2)


# --------------------------------------------------------------------------------------------
# records of the layout


@dataclass
class _Wall:
    name: str
    origin: FloatArray  # (3,) its ground-level start
    u: FloatArray  # (3,) unit, horizontal, along the wall
    length_m: float
    height_m: float
    windows: list[tuple[float, float, float, float]] = field(default_factory=list)
    instance_id: int = 0
    blocked: list[tuple[float, float, float, float]] = field(default_factory=list)

    @property
    def normal(self) -> FloatArray:
        n: FloatArray = np.cross(self.u, np.array([0.0, 0.0, 1.0]))
        return n

    def point(self, s: Any, z: Any) -> FloatArray:
        """World points (N, 3) of wall coordinates s (N,), z (N,)."""
        s = np.asarray(s, dtype=np.float64).reshape(-1, 1)
        z = np.asarray(z, dtype=np.float64).reshape(-1, 1)
        out: FloatArray = self.origin + s * self.u + z * np.array([0.0, 0.0, 1.0])
        return out


@dataclass
class _Placed:
    kind: str
    wall: _Wall
    storey: int
    polygon: FloatArray  # (K, 2) wall coordinates (s, z), counter-clockwise
    shape: str
    baseline: bool
    fault_id: int | None = None


def _polygon_area_2d(p: FloatArray) -> float:
    """Signed shoelace area of a (K, 2) polygon (> 0 counter-clockwise)."""
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _polygon_centroid_2d(p: FloatArray) -> FloatArray:
    x, y = p[:, 0], p[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    a = 0.5 * np.sum(cross)
    cx = np.sum((x + np.roll(x, -1)) * cross) / (6 * a)
    cy = np.sum((y + np.roll(y, -1)) * cross) / (6 * a)
    return np.array([cx, cy])


def polygon_area_m2(outline: Any) -> float:
    """Area of a planar polygon (K, 3) in m² (Newell's method, any orientation in space)."""
    p = np.asarray(outline, dtype=np.float64)
    q = np.roll(p, -1, axis=0)
    return float(0.5 * np.linalg.norm(np.cross(p, q).sum(axis=0)))


def _rect(cs: float, cz: float, w: float, h: float) -> FloatArray:
    return np.array(
        [
            [cs - w / 2, cz - h / 2],
            [cs + w / 2, cz - h / 2],
            [cs + w / 2, cz + h / 2],
            [cs - w / 2, cz + h / 2],
        ]
    )


def _blob(
    rng: np.random.Generator, area_m2: float, aspect: float, irregularity: float
) -> FloatArray:
    """A star-shaped irregular polygon (24, 2) around the origin, counter-clockwise, of exactly
    ``area_m2`` and about ``aspect`` width / height."""
    k = 24
    theta = 2 * np.pi * (np.arange(k) + rng.uniform(-0.3, 0.3, k)) / k
    noise = rng.normal(0.0, 1.0, k)
    noise = 0.25 * np.roll(noise, 1) + 0.5 * noise + 0.25 * np.roll(noise, -1)
    r = np.clip(1.0 + irregularity * noise / max(float(noise.std()), 1e-9), 0.5, 1.6)
    pts = np.stack(
        [r * np.cos(theta) * math.sqrt(aspect), r * np.sin(theta) / math.sqrt(aspect)], 1
    )
    out: FloatArray = pts * math.sqrt(area_m2 / _polygon_area_2d(pts))
    return out


# --------------------------------------------------------------------------------------------
# layout


def _layout(rng: np.random.Generator, p: FacadeParams) -> tuple[list[_Wall], float, float, float]:
    wa = float(rng.uniform(*p.front_length_range_m))
    wb = float(rng.uniform(*p.side_length_range_m))
    height = p.n_storeys * p.storey_height_m
    ex, ey = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    walls = [  # counter-clockwise seen from above: outward normal u × z
        _Wall("A", np.array([0.0, 0, 0]), ex, wa, height),
        _Wall("D", np.array([wa, 0.0, 0]), ey, wb, height),
        _Wall("C", np.array([wa, wb, 0.0]), -ex, wa, height),
        _Wall("B", np.array([0.0, wb, 0]), -ey, wb, height),
    ]
    for wall in walls:
        if wall.name not in ("A", "B"):
            continue
        n = max(1, int(wall.length_m // p.window_spacing_m))
        pitch = wall.length_m / n
        for k in range(p.n_storeys):
            z0 = k * p.storey_height_m + p.window_sill_height_m
            for i in range(n):
                s = pitch * (i + 0.5)
                w2 = p.window_width_m / 2
                wall.windows.append((s - w2, s + w2, z0, z0 + p.window_height_m))
        for s0, s1, z0, z1 in wall.windows:  # the opening, its sill below
            wall.blocked.append((s0, s1, z0 - p.sill_thickness_m, z1))
    return walls, wa, wb, height


def _storey_range(p: FacadeParams, k: int) -> tuple[float, float]:
    """The z range of storey k where a defect may lie (off the plinth, strips and roof gap)."""
    half_tb = p.thermal_bridge_height_m / 2
    lo = k * p.storey_height_m + (half_tb if k > 0 else p.plinth_height_m)
    top = p.n_storeys * p.storey_height_m
    hi = (k + 1) * p.storey_height_m
    hi = hi - p.roof_gap_height_m if k == p.n_storeys - 1 else min(hi - half_tb, top)
    return lo, hi


def _fits(wall: _Wall, poly: FloatArray, p: FacadeParams, z_range: tuple[float, float]) -> bool:
    c = p.defect_clearance_m + p.defect_edge_m / 2
    s0, z0 = poly.min(axis=0) - c
    s1, z1 = poly.max(axis=0) + c
    if s0 < 0 or s1 > wall.length_m or z0 < z_range[0] or z1 > z_range[1]:
        return False
    return all(s1 <= b0 or s0 >= b1 or z1 <= c0 or z0 >= c1 for b0, b1, c0, c1 in wall.blocked)


def _block(wall: _Wall, poly: FloatArray, pad_m: float = 0.0) -> None:
    (s0, z0), (s1, z1) = poly.min(axis=0) - pad_m, poly.max(axis=0) + pad_m
    wall.blocked.append((float(s0), float(s1), float(z0), float(z1)))


def _place(
    rng: np.random.Generator,
    shape_at_origin: FloatArray,
    choices: list[tuple[_Wall, int]],
    p: FacadeParams,
    what: str,
    *,
    shrink: bool = False,
) -> tuple[_Wall, int, FloatArray]:
    """Put a polygon (K, 2) centred near the origin somewhere free on one of the (wall, storey)
    ``choices``; with ``shrink``, a shape that finds no place is scaled by 0.9 and tried again
    (up to 8 times)."""
    shape = shape_at_origin
    for _ in range(8 if shrink else 1):
        lo_s, lo_z = shape.min(axis=0)
        hi_s, hi_z = shape.max(axis=0)
        for _ in range(30):
            wall, k = choices[int(rng.integers(len(choices)))]
            zr = _storey_range(p, k)
            if wall.length_m - hi_s < -lo_s or zr[1] - hi_z < zr[0] - lo_z:
                continue
            for _ in range(60):
                cs = rng.uniform(-lo_s, wall.length_m - hi_s)
                cz = rng.uniform(zr[0] - lo_z, zr[1] - hi_z)
                poly = shape + np.array([cs, cz])
                if _fits(wall, poly, p, zr):
                    _block(wall, poly, p.defect_edge_m / 2)
                    return wall, k, poly
        shape = shape * 0.9
    msg = (
        f"facade: no free place left for {what}; ask for fewer faults or enlarge the building "
        "(FacadeParams.front_length_range_m, side_length_range_m)"
    )
    raise InputError(msg)


def _storey_index(p: FacadeParams, which: Storey) -> int:
    return {"bottom": 0, "middle": p.n_storeys // 2, "top": p.n_storeys - 1}[which]


# --------------------------------------------------------------------------------------------
# meshes


def _wall_mesh(
    wall: _Wall, z0: float, z1: float, holes: Sequence[tuple[float, float, float, float]]
) -> geo.Mesh:
    """The outer face of ``wall`` between heights z0 and z1, openings ``holes`` (s0, s1, zb, zt)
    left out: a grid on the openings' edges, outward normals."""
    bs = sorted({0.0, wall.length_m, *(h[0] for h in holes), *(h[1] for h in holes)})
    bz = sorted(
        {z0, z1, *(h[2] for h in holes if z0 < h[2] < z1), *(h[3] for h in holes if z0 < h[3] < z1)}
    )
    parts: list[geo.Mesh] = []
    up = np.array([0.0, 0.0, 1.0])
    for sa, sb in itertools.pairwise(bs):
        for za, zb in itertools.pairwise(bz):
            sm, zm = (sa + sb) / 2, (za + zb) / 2
            if any(h[0] < sm < h[1] and h[2] < zm < h[3] for h in holes):
                continue
            corner = wall.point(sa, za)[0]
            parts.append(geo.quad(corner, wall.u * (sb - sa), up * (zb - za)))
    return geo.merge(parts)


def _window_meshes(
    wall: _Wall, opening: tuple[float, float, float, float], p: FacadeParams
) -> tuple[geo.Mesh, geo.Mesh, geo.Mesh]:
    """(reveals, glass, frame + sill) of one window opening."""
    s0, s1, z0, z1 = opening
    n, u, up = wall.normal, wall.u, np.array([0.0, 0.0, 1.0])
    d, w, h = p.reveal_depth_m, s1 - s0, z1 - z0
    p00 = wall.point(s0, z0)[0]
    p10 = wall.point(s1, z0)[0]
    p01 = wall.point(s0, z1)[0]
    inward = -n * d
    reveals = geo.merge(
        [
            geo.quad(p00, inward, up * h),  # left jamb, faces +u
            geo.quad(p10, up * h, inward),  # right jamb, faces -u
            geo.quad(p00, u * w, inward),  # sill reveal, faces up
            geo.quad(p01, inward, u * w),  # lintel reveal, faces down
        ]
    )
    glass = geo.quad(p00 + inward, u * w, up * h)
    R = np.stack([u, -n, up], axis=1)  # local x along the wall, y inward, z up (det +1)
    fw, fd = p.frame_width_m, p.frame_depth_m
    depth_c = d - fd / 2  # frame centre: against the glass
    mid_s, mid_z = (s0 + s1) / 2, (z0 + z1) / 2

    def at(s: float, z: float, depth: float) -> FloatArray:
        out: FloatArray = wall.point(s, z)[0] - n * depth
        return out

    frame = [
        geo.box(at(s0 + fw / 2, mid_z, depth_c), (fw, fd, h), R=R),
        geo.box(at(s1 - fw / 2, mid_z, depth_c), (fw, fd, h), R=R),
        geo.box(at(mid_s, z0 + fw / 2, depth_c), (w - 2 * fw, fd, fw), R=R),
        geo.box(at(mid_s, z1 - fw / 2, depth_c), (w - 2 * fw, fd, fw), R=R),
        # the sill: in front of the wall below the opening
        geo.box(
            at(mid_s, z0 - p.sill_thickness_m / 2, -p.sill_projection_m / 2),
            (w + 0.06, p.sill_projection_m, p.sill_thickness_m),
            R=R,
        ),
    ]
    return reveals, glass, geo.merge(frame)


# --------------------------------------------------------------------------------------------
# thermal model


def _surface_c(p: FacadeParams, t_in: float, t_out: float, r_insulation: float) -> float:
    """Outer surface temperature of the wall, °C: 1D steady conduction."""
    r_tot = (
        p.inside_surface_resistance_m2k_w
        + p.masonry_resistance_m2k_w
        + r_insulation
        + p.outside_surface_resistance_m2k_w
    )
    return t_out + (t_in - t_out) * p.outside_surface_resistance_m2k_w / r_tot


def _u_surface_c(p: FacadeParams, t_in: float, t_out: float, u_w_m2k: float) -> float:
    """Outer surface temperature of an element of thermal transmittance ``u_w_m2k``."""
    return t_out + (t_in - t_out) * u_w_m2k * p.outside_surface_resistance_m2k_w


def _contrasts(p: FacadeParams, t_in: float, t_out: float) -> dict[str, float]:
    r = p.insulation_thickness_m / p.insulation_conductivity_w_mk
    base = _surface_c(p, t_in, t_out, r)
    return {
        "missing_insulation": _surface_c(p, t_in, t_out, 0.0) - base,
        "reduced_thickness": _surface_c(p, t_in, t_out, r * p.reduced_thickness_fraction) - base,
        "water_infiltration": _surface_c(p, t_in, t_out, r / p.wet_conductivity_factor) - base,
        "thermal_bridge": _surface_c(p, t_in, t_out, r * p.thermal_bridge_insulation_fraction)
        - base,
        "roof_gap": _surface_c(p, t_in, t_out, r * p.roof_gap_insulation_fraction) - base,
        "heater_shadow": _surface_c(p, t_in + p.heater_excess_c, t_out, r) - base,
    }


# --------------------------------------------------------------------------------------------
# build


def _resolve_params(params: FacadeParams | Mapping[str, Any] | None) -> FacadeParams:
    convert = {"baseline_defects": lambda v: tuple(map(tuple, v))}
    return resolve_params(FacadeParams, params, scene="facade", convert=convert)


def _check_faults(faults: Sequence[str]) -> None:
    check_faults(faults, FAULT_KINDS, scene="facade")


def _center(mesh: geo.Mesh) -> list[float]:
    v = mesh[0]
    return [float(x) for x in (v.min(axis=0) + v.max(axis=0)) / 2]


def build(
    *,
    seed: int = 0,
    faults: Sequence[str] = (),
    state: int = 0,
    params: FacadeParams | Mapping[str, Any] | None = None,
) -> Scene:
    """The facade of ``seed`` at inspection ``state``, with the seed's baseline defects plus
    one added defect per entry of ``faults`` (kinds from :data:`FAULT_KINDS`, repeats allowed).

    Deterministic: layout and baseline defects from ``np.random.default_rng(seed)``, the state's
    nuisance from ``default_rng([seed, state, 1])``, fault k of kind i from
    ``default_rng([seed, 2, i, k])``. Raises InputError for an unknown fault kind or when no
    free place is left for a fault.
    """
    p = _resolve_params(params)
    _check_faults(faults)
    lrng = np.random.default_rng(seed)
    walls, wa, wb, height = _layout(lrng, p)
    by_name = {w.name: w for w in walls}
    front, side = by_name["A"], by_name["B"]

    # the state's climate and the thermal contrasts it gives
    srng = np.random.default_rng([seed, state, 1])
    t_out = p.outside_temperature_c + float(srng.uniform(-p.outside_jitter_c, p.outside_jitter_c))
    humidity = float(
        np.clip(p.ambient_humidity + srng.uniform(-1, 1) * p.humidity_jitter, 0.05, 0.99)
    )
    t_in = p.inside_temperature_c
    r_ins = p.insulation_thickness_m / p.insulation_conductivity_w_mk
    t_wall = _surface_c(p, t_in, t_out, r_ins)
    dt = _contrasts(p, t_in, t_out)

    # strips that are not defects: slab-edge thermal bridges and the roof gap (A and B)
    patches: list[SurfacePatch] = []
    strips: list[tuple[_Wall, float, float, str]] = []
    for wall in (front, side):
        for k in range(1, p.n_storeys):
            zc = k * p.storey_height_m
            strips.append(
                (
                    wall,
                    zc - p.thermal_bridge_height_m / 2,
                    zc + p.thermal_bridge_height_m / 2,
                    "thermal_bridge",
                )
            )
        strips.append((wall, height - p.roof_gap_height_m, height, "roof_gap"))

    # baseline defects (IR-SfM Table 2) and the heater's shadow: the paper's stream
    placed: list[_Placed] = []
    for kind, lab_area, which in p.baseline_defects:
        area = lab_area * p.model_scale**2
        k = _storey_index(p, which)
        aspect = 4 / 3 if kind == "water_infiltration" else 1.0
        shape = _rect(0, 0, math.sqrt(area * aspect), math.sqrt(area / aspect))
        wall, k, poly = _place(lrng, shape, [(front, k)], p, f"the baseline {kind}")
        placed.append(_Placed(kind, wall, k, poly, "rectangle", baseline=True))
    r_h = p.heater_radius_m
    heater_shape = _rect(0, 0, 3 * r_h, 3 * r_h)  # ±1.5 radii: 1 % of the contrast left
    _, _, heater_box = _place(lrng, heater_shape, [(front, 0)], p, "the heater")
    heater_c = front.point(*heater_box.mean(axis=0))[0]

    # faults, in the order of FAULT_KINDS, each from its own stream
    choices = [(w, k) for w in (front, side) for k in range(p.n_storeys)]
    fault_id = 0
    for i, kind in enumerate(FAULT_KINDS):
        for occurrence in range(sum(1 for f in faults if f == kind)):
            frng = np.random.default_rng([seed, 2, i, occurrence])
            area = math.exp(frng.uniform(*np.log(p.fault_area_range_m2))) * p.model_scale**2
            if kind == "water_infiltration":
                shape = _blob(frng, area, p.water_aspect, p.water_irregularity)
                shape_name = "blob"
            else:
                aspect = math.exp(frng.uniform(*np.log(p.fault_aspect_range)))
                shape = _rect(0, 0, math.sqrt(area * aspect), math.sqrt(area / aspect))
                shape_name = "rectangle"
            fault_id += 1
            what = f"fault {kind} #{occurrence + 1}"
            wall, k, poly = _place(frng, shape, choices, p, what, shrink=True)
            placed.append(
                _Placed(kind, wall, k, poly, shape_name, baseline=False, fault_id=fault_id)
            )

    # objects: ids in a fixed order, independent of state and faults
    objects: list[SceneObject] = []
    object_meta: list[dict[str, Any]] = []

    def add(name: str, label: str, mesh: geo.Mesh, material: Material, temperature_c: float) -> int:
        iid = len(objects) + 1
        objects.append(
            SceneObject(
                iid,
                name,
                label,
                np.ascontiguousarray(mesh[0], dtype=np.float64),
                np.ascontiguousarray(mesh[1], dtype=np.int32),
                material,
                float(temperature_c),
            )
        )
        object_meta.append(
            {"instance_id": iid, "name": name, "label": label, "center_m": _center(mesh)}
        )
        return iid

    d = p.route_standoff_m
    margin = d + 10.0
    ground = geo.quad((-margin, -margin, 0.0), (wa + 2 * margin, 0, 0), (0, wb + 2 * margin, 0))
    add("ground", "ground", ground, PAVING, t_out - 1.0)
    plinth = geo.merge([_wall_mesh(w, 0.0, p.plinth_height_m, []) for w in walls])
    add("plinth", "plinth", plinth, BRICK, _surface_c(p, t_in, t_out, r_ins * 0.5))
    reveal_meshes: dict[str, list[geo.Mesh]] = {w.name: [] for w in walls}
    window_meshes: list[tuple[_Wall, int, geo.Mesh, geo.Mesh]] = []
    for wall in walls:
        for j, opening in enumerate(wall.windows):
            reveals, glass, frame = _window_meshes(wall, opening, p)
            reveal_meshes[wall.name].append(reveals)
            window_meshes.append((wall, j, glass, frame))
    for wall in walls:
        mesh = geo.merge(
            [_wall_mesh(wall, p.plinth_height_m, height, wall.windows), *reveal_meshes[wall.name]]
        )
        wall.instance_id = add(f"wall_{wall.name}", "wall", mesh, RENDER, t_wall)
    o = p.roof_overhang_m
    roof = geo.box(
        (wa / 2, wb / 2, height + p.roof_thickness_m / 2),
        (wa + 2 * o, wb + 2 * o, p.roof_thickness_m),
    )
    add("roof", "roof", roof, ROOF, t_out - 1.5)
    t_glass = _u_surface_c(p, t_in, t_out, p.window_u_w_m2k)
    t_frame = _u_surface_c(p, t_in, t_out, p.frame_u_w_m2k)
    for wall, j, glass, frame in window_meshes:
        add(f"window_{wall.name}{j + 1}", "window", glass, GLASS, t_glass)
        add(f"window_frame_{wall.name}{j + 1}", "window_frame", frame, FRAME, t_frame)

    # patches: strips, the heater, the defects
    def polygon3(wall: _Wall, poly: FloatArray) -> tuple[tuple[float, float, float], ...]:
        pts = wall.point(poly[:, 0], poly[:, 1])
        return tuple((float(a), float(b), float(c)) for a, b, c in pts)

    for wall, z0, z1, label in strips:
        rect = np.array([[0.0, z0], [wall.length_m, z0], [wall.length_m, z1], [0.0, z1]])
        patches.append(
            SurfacePatch(
                wall.instance_id,
                "polygon",
                polygon=polygon3(wall, rect),
                delta_t_c=dt[label],
                edge_m=p.defect_edge_m,
                label=label,
            )
        )
    patches.append(
        SurfacePatch(
            front.instance_id,
            "disk",
            center=(float(heater_c[0]), float(heater_c[1]), float(heater_c[2])),
            radius_m=r_h,
            delta_t_c=dt["heater_shadow"],
            profile="gaussian",
            label="heater_shadow",
        )
    )
    defects: list[Defect] = []
    truths: list[FaultTruth] = []
    for defect_id, item in enumerate(placed, start=1):
        outline = polygon3(item.wall, item.polygon)
        area = polygon_area_m2(outline)
        patches.append(
            SurfacePatch(
                item.wall.instance_id,
                "polygon",
                polygon=outline,
                delta_t_c=dt[item.kind],
                edge_m=p.defect_edge_m,
                label=item.kind,
            )
        )
        (s0, z0), (s1, z1) = item.polygon.min(axis=0), item.polygon.max(axis=0)
        centroid = item.wall.point(*_polygon_centroid_2d(item.polygon))[0]
        defects.append(
            Defect(
                defect_id,
                item.kind,
                item.wall.instance_id,
                outline,
                area_m2=area,
                width_m=float(s1 - s0),
                length_m=float(z1 - z0),
                extra={
                    "class": "subsurface",
                    "baseline": item.baseline,
                    "fault_id": item.fault_id,
                    "wall": item.wall.name,
                    "storey": item.storey,
                    "shape": item.shape,
                    "delta_t_c": dt[item.kind],
                    "edge_m": p.defect_edge_m,
                    "centroid_m": [float(x) for x in centroid],
                },
            )
        )
        if item.fault_id is not None:
            truths.append(
                FaultTruth(
                    item.fault_id,
                    item.kind,
                    item.wall.instance_id,
                    (float(centroid[0]), float(centroid[1]), float(centroid[2])),
                    {
                        "class": "subsurface",
                        "defect_id": defect_id,
                        "area_m2": area,
                        "delta_t_c": dt[item.kind],
                    },
                )
            )

    pitch = math.degrees(math.atan2(height / 2 - p.camera_height_m, d))
    metadata: dict[str, Any] = {
        "scene": NAME,
        "seed": int(seed),
        "state": int(state),
        "faults": list(faults),
        "params": dataclasses.asdict(p),
        "building": {
            "size_m": [wa, wb, height],
            "n_storeys": p.n_storeys,
            "storey_height_m": p.storey_height_m,
            "plinth_height_m": p.plinth_height_m,
        },
        "walls": {
            w.name: {
                "instance_id": w.instance_id,
                "origin_m": [float(x) for x in w.origin],
                "u": [float(x) for x in w.u],
                "normal": [float(x) for x in w.normal],
                "length_m": w.length_m,
                "height_m": w.height_m,
                "windows": [list(x) for x in w.windows],
            }
            for w in walls
        },
        "thermal": {
            "inside_temperature_c": t_in,
            "outside_temperature_c": t_out,
            "wall_surface_temperature_c": t_wall,
            "delta_t_c": dt,
            "u_wall_w_m2k": 1.0
            / (
                p.inside_surface_resistance_m2k_w
                + p.masonry_resistance_m2k_w
                + r_ins
                + p.outside_surface_resistance_m2k_w
            ),
        },
        "objects": object_meta,
        "changed_object_ids": sorted({t.object_id for t in truths}),
        "route": {
            "standoff_m": d,
            "camera_height_m": p.camera_height_m,
            "camera_pitch_deg": pitch,
            "facade_side": "left",
        },
    }
    scene = Scene(
        name=NAME,
        objects=tuple(objects),
        patches=tuple(patches),
        defects=tuple(defects),
        faults=tuple(truths),
        ambient_temperature_c=t_out,
        ambient_humidity=humidity,
        reflected_temperature_c=t_out - p.sky_depression_c,
        lamp_rgb=(1.0, 1.0, 1.0),
        bounds_m=((-d - 3.0, -d - 3.0, 0.0), (wa + d + 3.0, wb + d + 3.0, height + 3.0)),
        metadata=metadata,
    )
    metadata["route_waypoints_m"] = _route(wa, wb, p).tolist()
    return scene


def _route(wa: float, wb: float, p: FacadeParams) -> FloatArray:
    d, over = p.route_standoff_m, p.route_overrun_m
    arc = np.linspace(
        math.pi, 1.5 * math.pi, max(3, math.ceil(0.5 * math.pi * d / p.route_spacing_m) + 1)
    )
    corners = np.concatenate(
        [
            [[-d, wb + over]],
            np.stack([d * np.cos(arc), d * np.sin(arc)], axis=1),
            [[wa + over, -d]],
        ]
    )
    pts = [corners[:1]]
    for a, b in itertools.pairwise(corners):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / p.route_spacing_m))
        pts.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    xy = np.concatenate(pts)
    return np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)


def route_waypoints(scene: Scene) -> FloatArray:
    """(K, 3) float64, map frame: ground points (z = 0) of a walk round the street corner at
    ``route.standoff_m`` from the facade, every ``route_spacing_m``: along wall B (x = −d) from
    past its far end towards the corner, a quarter circle of radius d round the corner, along
    wall A (y = −d) past its far end. Walking this way the facade is on the walker's *left*
    (base_link +y): the camera should look left, pitched up by ``route.camera_pitch_deg`` to
    hold all storeys (IR-SfM Sec. 3.1: the camera moved round the building, 80 % overlap)."""
    return np.asarray(scene.metadata["route_waypoints_m"], dtype=np.float64)
