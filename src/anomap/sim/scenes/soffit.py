"""Soffit: a parking-garage ceiling or a concrete bridge soffit with spalls, cracks and
delaminations of known area, width and length (Charron et al., SLAM-centric inspection).

The two sites of Charron et al. (Sec. 5.1), picked by :attr:`SoffitParams.structure`:

``garage`` (default; the Duke Street parking garage, Sec. 5.1.2)
    "a public multi-floor parking garage with concrete slabs, girders, and columns": a grid of
    ``n_bays_x × n_bays_y`` bays, square columns 0.65 m wide (Table 9, measurement 6: "the width
    of the column"), downstand girders on every column line, the slab soffit 3 m above the
    floor (Table 3, the garage case), perimeter walls. The UGV "drove straight down one of the
    bays, turned around, and returned".
``bridge`` (the Park Street bridge, Sec. 5.1.1)
    "a concrete box girder bridge with one center concrete pier and two concrete abutment
    walls", spanning "a two-lane public road with a clearance of 3.4 m", "one sidewalk on each
    side of the road": a flat deck soffit over a road, a pier of round columns under a pier cap
    along the road's centre line, an abutment wall at each end, edge beams under the deck's
    edges.

Layout (map frame, metres, z up, floor/road at z = 0, soffit at ``metadata["soffit_z_m"]``):
garage columns stand on the grid ``(i · bay_x, j · bay_y)``; the bridge's road runs along x
under the deck ``x ∈ [0, bridge_width_m]``, the pier at y = 0, the abutments' faces at
``y = ±bridge_span_m``. Bay sizes are drawn from ``np.random.default_rng(seed)``, as are the
baseline defects; ``state`` changes only the nuisance (ambient ±``ambient_jitter_c``, humidity).

Defects (Charron et al. Sec. 3.2.2: "cracks, spalls, and delamination of concrete"; Tables 5–6):

spall
    A real depression of the soffit, inside a star-shaped irregular outline of exactly
    ``area_m2`` (Table 5: hull areas 0.39–7.91 m²; default range 0.2–2.0 m² keeps it inside a
    bay): a flat bottom at ``depth_m`` and a linear rim over the outer ``spall_edge_fraction``
    of every ray from its centre. The deck mesh is built around it (a fan from the centre, a
    ring at the rim's foot, the outline, then the square it sits in), so the mesh *is* that
    depression: its deepest vertices lie exactly ``depth_m`` into the slab and its volume is
    exactly ``extra["volume_m3"]`` (= 2·A·d·I(e), I(e) = (1−e)²/2 + e/2 − e²/3). Where deeper
    than the rebar cover it shows exposed reinforcement (seed Sec. 4.1: "exposed
    re-enforcing bars"): rust-coloured polyline patches on its bottom; its broken surface is a
    lighter colour patch.
crack
    A polyline SurfacePatch of the true width (log-uniform 0.3–3 mm; seed Table 3 finds cracks
    from 2.1 mm at 3 m and 3.5 mm at 5 m) and length (Table 6: 0.19–1.4 m) on the soffit or on a
    column face (garage; Fig. 9 "cracking on a column") or an abutment face (bridge), dark,
    with a wider faint halo (staining along the crack) so that cameras with a coarser ground
    sampling still see it. ``length_m`` is the polyline's length, ``width_m`` the true width;
    ``area_m2`` is None (the seeds measure a crack by length), its bounding box is in ``extra``.
delamination
    A hollow, slightly raised area (``delamination_raise_m`` at its centre, a smooth dome) with
    a thermal contrast (a warmer patch with a soft edge; IR-SfM Sec. 2.1: defects in civil
    structures can be "lower than 1.0 °C") and a faint discoloration (Charron et al. Sec. 5.4 labels
    "a repaired section" a delamination). Table 5: 2.61 m².

The default site holds ``n_spalls``, ``n_cracks`` and ``n_delaminations`` baseline defects
(``extra["baseline"]`` True, no FaultTruth). Each entry of ``faults`` adds one more defect of
that kind (a FaultTruth and a Defect). Fault k of a kind comes from its own random stream
(``[seed, 2, kind, k]``), independent of ``state``: a fault asked for again in a later state is
the same defect. Defects are placed spalls first, then delaminations, then cracks, baseline
before faults, each avoiding all placed before it (and the girders, columns and pier cap); a
drawn defect too large for any free place is shrunk by steps of 0.9 (the Defect records what
was placed). Outlines are counter-clockwise seen from below (from the visible side); every
outline lies on its object's undisturbed surface.

``Scene.metadata`` keys (JSON-ready):

``scene``, ``seed``, ``state``, ``faults``
    name and the arguments of :func:`build` (``faults`` as a list).
``params``
    ``dataclasses.asdict`` of the :class:`SoffitParams` used; ``structure`` repeated on top.
``soffit_z_m``, ``floor_z_m``, ``deck_instance_id``
    heights of the undisturbed soffit and the floor; the deck's instance id.
``bays_m``
    garage: ``[bay_x, bay_y]`` drawn; bridge: ``[bridge_width_m, bridge_span_m]``.
``panels_m``
    the free soffit rectangles ``[x0, x1, y0, y1]`` between girders where defects may lie.
``columns_m``
    column centres ``[x, y]``.
``nominal_ambient``
    ``{"temperature_c", "humidity"}`` before the state's nuisance.
``objects``
    one dict per object: ``instance_id``, ``name``, ``label``, ``center_m``.
``changed_object_ids``
    ids of the objects a fault changed (the deck's mesh round an added spall or delamination,
    the surface under an added crack).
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
Rect = tuple[float, float, float, float]  # x0, x1, y0, y1 (or s0, s1, t0, t1 on a face)

NAME = "soffit"
FAULT_KINDS: tuple[str, ...] = ("spall", "crack", "delamination")
#: Charron et al. Sec. 5.1: both datasets "were collected with the UGV" (a Clearpath Husky) driving
#: under the structure.
DEFAULT_PLATFORM = "ground_route"
#: Charron et al. Table 1 and Sec. 4.2: Velodyne VLP-16, the inspection RGB camera, the Xsens IMU,
#: and on the UGV an upward FLIR ADK infrared camera (640 × 512).
DEFAULT_SENSORS: tuple[str, ...] = ("lidar_vlp16", "rgb", "thermal_640x512", "imu")

#: Placement order of the defect kinds (areas first, thin cracks last).
_PLACEMENT_ORDER = ("spall", "delamination", "crack")


@dataclass(frozen=True)
class SoffitParams:
    """Every size, temperature and defect range of the soffit; defaults cite Charron et al.
    (Sec. 5, Tables 3, 5, 6, 9)."""

    structure: Literal["garage", "bridge"] = "garage"
    """Charron et al. Sec. 5.1: the Duke Street parking garage or the Park Street bridge."""

    # -- garage (Sec. 5.1.2) ---------------------------------------------------------------
    garage_height_m: float = 3.0
    """Table 3: the garage case, 3 m from the floor to the soffit (Ontario's minimum: 2.1 m)."""
    bay_x_range_m: tuple[float, float] = (7.5, 8.5)
    """Column spacing along the drive aisles (drawn; the seed gives none: three 2.6 m stalls)."""
    bay_y_range_m: tuple[float, float] = (7.2, 7.8)
    n_bays_x: int = 3
    n_bays_y: int = 2
    aisle_m: float = 3.0
    """Floor beyond the outer column lines, to the perimeter walls (room to turn)."""
    column_width_m: float = 0.65
    """Table 9, measurement 6: the column with the crack is 0.65 m wide."""
    girder_width_m: float = 0.45
    girder_depth_m: float = 0.5
    deck_thickness_m: float = 0.25

    # -- bridge (Sec. 5.1.1) ---------------------------------------------------------------
    bridge_clearance_m: float = 3.4
    """Sec. 5.1.1: "a clearance of 3.4 m"."""
    bridge_span_m: float = 5.5
    """Pier axis to abutment face: a 3.5 m lane and a 2 m sidewalk ("a two-lane public road",
    "one sidewalk on each side")."""
    bridge_width_m: float = 8.0
    """Deck width along the road below (it carries a railway track; not in the seed)."""
    pier_columns: int = 3
    pier_column_radius_m: float = 0.45
    pier_cap_width_m: float = 1.2
    pier_cap_depth_m: float = 0.6
    abutment_thickness_m: float = 1.0
    edge_beam_width_m: float = 0.4
    edge_beam_depth_m: float = 0.6

    # -- defects ---------------------------------------------------------------------------
    n_spalls: int = 2
    n_cracks: int = 4
    n_delaminations: int = 1
    """Baseline defects of every state (Table 5: the bridge had 3 spalls and 1 delamination;
    Table 6: the garage 7 cracks; Sec. 5.1.2: "some spalling and cracking")."""
    spall_area_range_m2: tuple[float, float] = (0.2, 2.0)
    """Log-uniform (Table 5: spall hull areas 0.39, 1.95 and 7.91 m²; capped to fit a bay)."""
    spall_depth_range_m: tuple[float, float] = (0.015, 0.06)
    """Uniform (the seed gives none: cover concrete, 25–50 mm, and a little beyond)."""
    spall_edge_fraction: float = 0.3
    """The rim's share of each ray from the centre to the outline."""
    spall_irregularity: float = 0.25
    spall_color_rgb: tuple[float, float, float] = (0.70, 0.67, 0.60)
    """Freshly broken concrete, lighter than the weathered soffit."""
    spall_color_alpha: float = 0.6
    rebar_cover_m: float = 0.025
    rebar_spacing_m: float = 0.2
    rebar_diameter_m: float = 0.016
    rebar_rgb: tuple[float, float, float] = (0.45, 0.25, 0.14)
    delamination_area_range_m2: tuple[float, float] = (0.3, 2.6)
    """Log-uniform (Table 5: the delamination, 2.61 m²)."""
    delamination_raise_m: float = 0.002
    delamination_delta_t_range_c: tuple[float, float] = (0.5, 1.5)
    """Uniform, warmer (the air gap insulates the cover from the slab's cooler core by day)."""
    delamination_edge_m: float = 0.05
    """Soft edge of the thermal footprint: lateral diffusion over the cover depth."""
    delamination_rgb: tuple[float, float, float] = (0.48, 0.46, 0.43)
    delamination_alpha: float = 0.15
    crack_length_range_m: tuple[float, float] = (0.19, 1.4)
    """Uniform (Table 6: 0.19–1.4 m)."""
    crack_width_range_m: tuple[float, float] = (0.0003, 0.003)
    """Log-uniform true widths (Table 3: 2.1 / 3.5 mm are the smallest cracks the inspection
    camera resolves at 3 / 5 m; hairline cracks exist below that)."""
    crack_segment_m: float = 0.04
    crack_wiggle_rad: float = 0.25
    """Segment-to-segment jitter of a crack's direction (jagged)."""
    crack_drift_rad: float = 0.05
    """Random-walk step of a crack's mean direction per segment (gently curving)."""
    crack_rgb: tuple[float, float, float] = (0.07, 0.07, 0.07)
    crack_halo_width_m: float = 0.006
    """Width of the faint stained band along a crack (at least 3 × its width)."""
    crack_halo_rgb: tuple[float, float, float] = (0.3, 0.3, 0.29)
    crack_halo_alpha: float = 0.35
    defect_clearance_m: float = 0.05
    """Least gap between defects and from girders, columns and panel edges."""

    # -- climate ---------------------------------------------------------------------------
    ambient_temperature_c: float = 15.0
    """Sec. 5.1: both datasets were recorded "mid-day on a clear day" (no temperature given)."""
    ambient_jitter_c: float = 1.0
    ambient_humidity: float = 0.6
    humidity_jitter: float = 0.05
    soffit_offset_c: float = -0.8
    """The shaded soffit lags the air."""
    column_offset_c: float = -0.4
    floor_offset_c: float = 0.5
    wall_offset_c: float = 0.0

    # -- route -----------------------------------------------------------------------------
    route_spacing_m: float = 0.5


# --------------------------------------------------------------------------------------------
# materials

CONCRETE = Material("concrete", (0.60, 0.59, 0.56), "concrete", 0.03, 0.25, 0.94, 0.45)
FLOOR_CONCRETE = Material("floor_concrete", (0.45, 0.45, 0.44), "concrete", 0.05, 0.2, 0.95, 0.35)
ASPHALT = Material("asphalt", (0.22, 0.22, 0.23), "concrete", 0.02, 0.3, 0.95, 0.2)
BLOCK_WALL = Material("concrete_block", (0.66, 0.65, 0.62), "tile", 0.2, 0.1, 0.93, 0.5)
PAINT_RGB = (0.88, 0.86, 0.78)


# --------------------------------------------------------------------------------------------
# layout records


@dataclass
class _Face:
    """A planar crack host: ``origin + s·u + t·v`` for ``(s, t)`` in ``rect``."""

    name: str
    object_name: str
    origin: FloatArray
    u: FloatArray
    v: FloatArray
    rect: Rect
    vertical: bool

    def point(self, st: FloatArray) -> FloatArray:
        out: FloatArray = self.origin + st[:, :1] * self.u + st[:, 1:2] * self.v
        return out


@dataclass
class _Part:
    name: str
    label: str
    mesh: geo.Mesh
    material: Material
    offset_c: float


@dataclass
class _Layout:
    structure: str
    soffit_z: float
    deck_rect: Rect
    deck_thickness: float
    bays: tuple[float, float]
    panels: list[Rect]
    columns: list[tuple[float, float]]
    faces: list[_Face]
    parts_before_deck: list[_Part]
    parts_after_deck: list[_Part]
    route: FloatArray
    lanes_y: list[float]
    paint: list[Rect]
    rebar_offset: tuple[float, float]


@dataclass
class _Star:
    """A spall or delamination: a star-shaped outline (K, 2) around ``center`` in the soffit's
    xy, inside the square host of half-size ``half``."""

    kind: str
    center: FloatArray
    outline: FloatArray
    half: float
    amount_m: float  # spall depth / delamination raise
    delta_t_c: float
    baseline: bool
    fault_id: int | None = None


@dataclass
class _Crack:
    face: _Face
    points: FloatArray  # (K, 2) face coordinates
    width_m: float
    baseline: bool
    fault_id: int | None = None


def _box(lo: Sequence[float], hi: Sequence[float]) -> geo.Mesh:
    lo_a, hi_a = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    return geo.box((lo_a + hi_a) / 2, hi_a - lo_a)


def _column_faces(name: str, cx: float, cy: float, a: float, height: float) -> list[_Face]:
    """The four side faces of a square column of half-width ``a`` (outward u × z)."""
    ex, ey, ez = np.eye(3)
    specs = [
        ("-y", (cx - a, cy - a), ex),
        ("+x", (cx + a, cy - a), ey),
        ("+y", (cx + a, cy + a), -ex),
        ("-x", (cx - a, cy + a), -ey),
    ]
    return [
        _Face(f"{name}{side}", name, np.array([x, y, 0.0]), u, ez, (0.0, 2 * a, 0.0, height), True)
        for side, (x, y), u in specs
    ]


def _garage(rng: np.random.Generator, p: SoffitParams) -> _Layout:
    bx = float(rng.uniform(*p.bay_x_range_m))
    by = float(rng.uniform(*p.bay_y_range_m))
    nx, ny, m = p.n_bays_x, p.n_bays_y, p.aisle_m
    H, gw, gd, a = p.garage_height_m, p.girder_width_m, p.girder_depth_m, p.column_width_m / 2
    x0, x1, y0, y1 = -m, nx * bx + m, -m, ny * by + m
    xs = [i * bx for i in range(nx + 1)]
    ys = [j * by for j in range(ny + 1)]
    col_h = H - gd
    before = [
        _Part(
            "floor",
            "floor",
            geo.quad((x0, y0, 0.0), (x1 - x0, 0, 0), (0, y1 - y0, 0)),
            FLOOR_CONCRETE,
            p.floor_offset_c,
        )
    ]
    after: list[_Part] = []
    for j, y in enumerate(ys):  # girders along x on every column line
        mesh = _box((xs[0] - gw / 2, y - gw / 2, H - gd), (xs[-1] + gw / 2, y + gw / 2, H))
        after.append(_Part(f"girder_x{j}", "beam", mesh, CONCRETE, p.soffit_offset_c))
    for i, x in enumerate(xs):  # along y, between the x girders
        segs = [
            _box((x - gw / 2, ya + gw / 2, H - gd), (x + gw / 2, yb - gw / 2, H))
            for ya, yb in itertools.pairwise(ys)
        ]
        after.append(_Part(f"girder_y{i}", "beam", geo.merge(segs), CONCRETE, p.soffit_offset_c))
    faces: list[_Face] = []
    columns: list[tuple[float, float]] = []
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            name = f"column_{i}_{j}"
            after.append(
                _Part(
                    name,
                    "column",
                    _box((x - a, y - a, 0.0), (x + a, y + a, col_h)),
                    CONCRETE,
                    p.column_offset_c,
                )
            )
            faces.extend(_column_faces(name, x, y, a, col_h))
            columns.append((x, y))
    walls = [
        geo.quad((x1, y0, 0.0), (x0 - x1, 0, 0), (0, 0, H)),  # faces +y
        geo.quad((x0, y1, 0.0), (x1 - x0, 0, 0), (0, 0, H)),  # faces -y
        geo.quad((x0, y0, 0.0), (0, y1 - y0, 0), (0, 0, H)),  # faces +x
        geo.quad((x1, y1, 0.0), (0, y0 - y1, 0), (0, 0, H)),  # faces -x
    ]
    after.append(_Part("perimeter_wall", "wall", geo.merge(walls), BLOCK_WALL, p.wall_offset_c))
    # free soffit: between girders, and between the outer girders and the walls
    xe = [x0, *[v for x in xs for v in (x - gw / 2, x + gw / 2)], x1]
    ye = [y0, *[v for y in ys for v in (y - gw / 2, y + gw / 2)], y1]
    panels = [
        (xe[2 * i], xe[2 * i + 1], ye[2 * j], ye[2 * j + 1])
        for i in range(nx + 2)
        for j in range(ny + 2)
    ]
    lanes = [(j + 0.5) * by for j in range(ny)]
    xa, xb = x0 + m / 2, x1 - m / 2
    corners: list[list[float]] = []
    for k, y in enumerate(lanes):
        ends = [xa, xb] if k % 2 == 0 else [xb, xa]
        corners.extend([[ends[0], y, 0.0], [ends[1], y, 0.0]])
    # lane edge lines: 0.1 m wide paint, 3 m either side of the lane's centre
    paint = [
        (xs[0], xs[-1], y + s * 3.0 - 0.05, y + s * 3.0 + 0.05) for y in lanes for s in (-1, 1)
    ]
    return _Layout(
        "garage",
        H,
        (x0, x1, y0, y1),
        p.deck_thickness_m,
        (bx, by),
        panels,
        columns,
        faces,
        before,
        after,
        np.asarray(corners, dtype=np.float64),
        lanes,
        paint,
        (float(rng.uniform(0, p.rebar_spacing_m)), float(rng.uniform(0, p.rebar_spacing_m))),
    )


def _bridge(rng: np.random.Generator, p: SoffitParams) -> _Layout:
    W, S, H = p.bridge_width_m, p.bridge_span_m, p.bridge_clearance_m
    ab, cw, cd = p.abutment_thickness_m, p.pier_cap_width_m, p.pier_cap_depth_m
    ew, ed = p.edge_beam_width_m, p.edge_beam_depth_m
    ex, ez = np.eye(3)[0], np.eye(3)[2]
    road = geo.quad((-12.0, -S - 8.0, 0.0), (W + 24.0, 0, 0), (0, 2 * S + 16.0, 0))
    before = [_Part("road", "floor", road, ASPHALT, p.floor_offset_c)]
    after = [
        _Part(
            "abutment_north",
            "abutment",
            _box((-2.0, S, 0.0), (W + 2.0, S + ab, H)),
            CONCRETE,
            p.wall_offset_c,
        ),
        _Part(
            "abutment_south",
            "abutment",
            _box((-2.0, -S - ab, 0.0), (W + 2.0, -S, H)),
            CONCRETE,
            p.wall_offset_c,
        ),
        _Part(
            "pier_cap",
            "beam",
            _box((ew, -cw / 2, H - cd), (W - ew, cw / 2, H)),
            CONCRETE,
            p.soffit_offset_c,
        ),
        _Part(
            "edge_beams",
            "beam",
            geo.merge([_box((0.0, -S, H - ed), (ew, S, H)), _box((W - ew, -S, H - ed), (W, S, H))]),
            CONCRETE,
            p.soffit_offset_c,
        ),
    ]
    columns: list[tuple[float, float]] = []
    for k in range(p.pier_columns):
        x = ew + (W - 2 * ew) * (k + 0.5) / p.pier_columns
        mesh = geo.cylinder((x, 0.0, 0.0), (x, 0.0, H - cd), p.pier_column_radius_m, segments=32)
        after.append(_Part(f"pier_column_{k}", "column", mesh, CONCRETE, p.column_offset_c))
        columns.append((x, 0.0))
    m = 0.3
    faces = [  # the abutments' faces towards the road, under the deck
        _Face(
            "abutment_north-y",
            "abutment_north",
            np.array([0.0, S, 0.0]),
            ex,
            ez,
            (m, W - m, m, H - ed - m),
            True,
        ),
        _Face(
            "abutment_south+y",
            "abutment_south",
            np.array([W, -S, 0.0]),
            -ex,
            ez,
            (m, W - m, m, H - ed - m),
            True,
        ),
    ]
    panels = [(ew, W - ew, cw / 2, S), (ew, W - ew, -S, -cw / 2)]
    lanes = [S / 2, -S / 2]
    xa, xb = -4.0, W + 4.0
    corners = [[xa, lanes[0], 0.0], [xb, lanes[0], 0.0], [xb, lanes[1], 0.0], [xa, lanes[1], 0.0]]
    paint = [(-12.0, W + 12.0, s * 3.5 - 0.06, s * 3.5 + 0.06) for s in (-1, 1)]  # lane edges
    return _Layout(
        "bridge",
        H,
        (0.0, W, -S - ab, S + ab),
        p.deck_thickness_m,
        (W, S),
        panels,
        columns,
        faces,
        before,
        after,
        np.asarray(corners, dtype=np.float64),
        lanes,
        paint,
        (float(rng.uniform(0, p.rebar_spacing_m)), float(rng.uniform(0, p.rebar_spacing_m))),
    )


# --------------------------------------------------------------------------------------------
# geometry of the defects


def _polygon_area_2d(poly: FloatArray) -> float:
    """Signed shoelace area of a (K, 2) polygon (> 0 counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_area_m2(outline: Any) -> float:
    """Area of a planar polygon (K, 3) in m² (Newell's method, any orientation in space)."""
    pts = np.asarray(outline, dtype=np.float64)
    return float(0.5 * np.linalg.norm(np.cross(pts, np.roll(pts, -1, axis=0)).sum(axis=0)))


def polyline_length_m(points: Any) -> float:
    """Length of a polyline (K, 3) in m."""
    pts = np.asarray(points, dtype=np.float64)
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def _star_outline(
    rng: np.random.Generator, area_m2: float, irregularity: float, k: int = 28
) -> FloatArray:
    """A star-shaped irregular outline (k, 2) around the origin, counter-clockwise, starting at
    its smallest polar angle in [0, 2π), of exactly ``area_m2``."""
    theta = 2 * np.pi * (np.arange(k) + rng.uniform(-0.3, 0.3, k)) / k
    noise = rng.normal(0.0, 1.0, k)
    noise = 0.25 * np.roll(noise, 1) + 0.5 * noise + 0.25 * np.roll(noise, -1)
    r = np.clip(1.0 + irregularity * noise / max(float(noise.std()), 1e-9), 0.55, 1.6)
    aspect = float(rng.uniform(0.6, 1.0))
    rot = float(rng.uniform(0, 2 * np.pi))
    pts = np.stack([r * np.cos(theta), r * np.sin(theta) * aspect], axis=1)
    c, s = math.cos(rot), math.sin(rot)
    pts = pts @ np.array([[c, s], [-s, c]])
    pts *= math.sqrt(area_m2 / _polygon_area_2d(pts))
    ang = np.mod(np.arctan2(pts[:, 1], pts[:, 0]), 2 * np.pi)
    out: FloatArray = np.roll(pts, -int(np.argmin(ang)), axis=0)
    return out


def _ray_radius(rel: FloatArray, phi: FloatArray) -> FloatArray:
    """Distance from the origin to a star-shaped polygon ``rel`` (K, 2; counter-clockwise,
    starting at its smallest angle) along the directions ``phi`` (N,)."""
    theta = np.mod(np.arctan2(rel[:, 1], rel[:, 0]), 2 * np.pi)
    k = np.searchsorted(theta, np.mod(phi, 2 * np.pi), side="right") - 1
    k = np.where(k < 0, len(rel) - 1, k)
    a, b = rel[k], rel[(k + 1) % len(rel)]
    d = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    e = b - a
    cross_de = d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0]
    out: FloatArray = (a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]) / cross_de
    return out


def _star_mesh(
    center: FloatArray,
    outline: FloatArray,
    half: float,
    rhos: Sequence[float],
    factors: Sequence[float],
) -> tuple[FloatArray, FloatArray, NDArray[np.int32]]:
    """A planar mesh of the square ``center ± half`` built round a star-shaped ``outline``
    (K, 2, counter-clockwise round ``center``): a vertex at the centre, rings at the scaled
    outlines ``rhos`` (0 < ρ ≤ 1, the last 1), then the square. Returns xy (V, 2), the
    displacement factor of each vertex (V,) (``factors[0]`` at the centre and ``factors[i]``
    on ring i, 0 on the square) and triangles (F, 3), counter-clockwise in xy."""
    rel = outline - center
    theta = np.mod(np.arctan2(rel[:, 1], rel[:, 0]), 2 * np.pi)
    corners = np.array([0.25, 0.75, 1.25, 1.75]) * np.pi
    phi = np.unique(np.concatenate([theta, corners]))
    phi = phi[np.concatenate([[True], np.diff(phi) > 1e-6])]
    n = len(phi)
    radius = _ray_radius(rel, phi)
    d = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    square = half / np.maximum(np.abs(d[:, 0]), np.abs(d[:, 1]))
    rings = [np.asarray(rho) * radius[:, None] * d for rho in rhos[1:]]
    xy = np.concatenate(
        [center[None], *(center + ring for ring in rings), center + square[:, None] * d]
    )
    fac = np.concatenate([[factors[0]], *(np.full(n, f) for f in factors[1:]), np.zeros(n)])
    j = np.arange(n)
    jn = (j + 1) % n
    tris = [np.stack([np.zeros(n, dtype=np.int64), 1 + j, 1 + jn], axis=1)]
    for r in range(len(rings)):  # ring r to ring r + 1 (the last "ring" is the square)
        a0, b0 = 1 + r * n, 1 + (r + 1) * n
        tris.append(np.stack([a0 + j, a0 + jn, b0 + jn], axis=1))
        tris.append(np.stack([a0 + j, b0 + jn, b0 + j], axis=1))
    f = np.concatenate(tris).astype(np.int32)
    return xy, fac, _ccw(xy, f)


def _ccw(xy: FloatArray, f: NDArray[np.int32]) -> NDArray[np.int32]:
    a, b, c = xy[f[:, 0]], xy[f[:, 1]], xy[f[:, 2]]
    signed = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    out = f.copy()
    out[signed < 0] = out[signed < 0][:, ::-1]
    return out


def _spall_rings(p: SoffitParams) -> tuple[list[float], list[float]]:
    e = p.spall_edge_fraction
    return [0.0, 1.0 - e, 1.0], [1.0, 1.0, 0.0]


_DOME_RHOS = [0.0, 0.25, 0.5, 0.75, 1.0]
_DOME_FACTORS = [float(math.cos(math.pi * r / 2) ** 2) for r in _DOME_RHOS]


def spall_volume_m3(area_m2: float, depth_m: float, edge_fraction: float) -> float:
    """Volume of a flat-bottomed depression with a linear rim over ``edge_fraction`` of every ray
    of a star-shaped outline of ``area_m2``: ``2 A d ∫₀¹ f(ρ) ρ dρ``."""
    e = edge_fraction
    return 2.0 * area_m2 * depth_m * ((1 - e) ** 2 / 2 + e / 2 - e**2 / 3)


def _deck_mesh(lay: _Layout, stars: list[_Star], p: SoffitParams) -> geo.Mesh:
    """The deck slab: its soffit (a grid on the defects' host squares, each host built round its
    outline and displaced), top and edges; outward normals."""
    x0, x1, y0, y1 = lay.deck_rect
    H, t = lay.soffit_z, lay.deck_thickness
    hosts = [
        (s.center[0] - s.half, s.center[0] + s.half, s.center[1] - s.half, s.center[1] + s.half)
        for s in stars
    ]
    bx = sorted({x0, x1, *(h[0] for h in hosts), *(h[1] for h in hosts)})
    by = sorted({y0, y1, *(h[2] for h in hosts), *(h[3] for h in hosts)})
    vs: list[FloatArray] = []
    fs: list[NDArray[np.int32]] = []
    offset = 0
    for xa, xb in itertools.pairwise(bx):
        for ya, yb in itertools.pairwise(by):
            xm, ym = (xa + xb) / 2, (ya + yb) / 2
            if any(h[0] < xm < h[1] and h[2] < ym < h[3] for h in hosts):
                continue
            vs.append(np.array([[xa, ya, H], [xb, ya, H], [xb, yb, H], [xa, yb, H]]))
            fs.append(np.array([[0, 2, 1], [0, 3, 2]], dtype=np.int32) + offset)  # faces -z
            offset += 4
    for s in stars:
        if s.kind == "spall":
            rhos, factors = _spall_rings(p)
            sign = 1.0  # into the slab
        else:
            rhos, factors = _DOME_RHOS, _DOME_FACTORS
            sign = -1.0  # bulging out, down
        xy, fac, f = _star_mesh(s.center, s.outline, s.half, rhos, factors)
        vs.append(np.concatenate([xy, (H + sign * s.amount_m * fac)[:, None]], axis=1))
        fs.append(f[:, ::-1] + offset)  # faces -z
        offset += len(xy)
    soffit = (np.concatenate(vs), np.concatenate(fs).astype(np.int32))
    sides = [
        geo.quad((x0, y0, H + t), (x1 - x0, 0, 0), (0, y1 - y0, 0)),  # top, +z
        geo.quad((x0, y0, H), (x1 - x0, 0, 0), (0, 0, t)),  # -y
        geo.quad((x1, y1, H), (x0 - x1, 0, 0), (0, 0, t)),  # +y
        geo.quad((x0, y1, H), (0, y0 - y1, 0), (0, 0, t)),  # -x
        geo.quad((x1, y0, H), (0, y1 - y0, 0), (0, 0, t)),  # +x
    ]
    return geo.merge([soffit, *sides])


def _rebar_lines(star: _Star, lay: _Layout, p: SoffitParams) -> list[FloatArray]:
    """Exposed reinforcement on a spall's flat bottom: segments (2, 2) of the rebar grid lines
    inside the bottom's outline (ρ ≤ 1 − e)."""
    rel = star.outline - star.center
    limit = 1.0 - p.spall_edge_fraction
    out: list[FloatArray] = []
    step = 0.005
    for axis in (0, 1):
        lo = star.center[axis] - star.half
        first = (
            lay.rebar_offset[axis]
            + math.ceil((lo - lay.rebar_offset[axis]) / p.rebar_spacing_m) * p.rebar_spacing_m
        )
        for c in np.arange(first, star.center[axis] + star.half, p.rebar_spacing_m):
            along = np.arange(
                star.center[1 - axis] - star.half, star.center[1 - axis] + star.half, step
            )
            pts = np.empty((len(along), 2))
            pts[:, axis], pts[:, 1 - axis] = c, along
            q = pts - star.center
            r = np.hypot(q[:, 0], q[:, 1])
            inside = r <= (limit - 0.01) * _ray_radius(rel, np.arctan2(q[:, 1], q[:, 0]))
            if not inside.any():
                continue
            edges = np.flatnonzero(np.diff(np.concatenate([[0], inside.astype(np.int8), [0]])))
            for a, b in zip(edges[::2], edges[1::2] - 1, strict=True):
                if b > a:
                    out.append(pts[[a, b]])
    return out


# --------------------------------------------------------------------------------------------
# placement


@dataclass
class _Occupancy:
    soffit: list[Rect] = field(default_factory=list)
    faces: dict[str, list[Rect]] = field(default_factory=dict)

    def free(self, host: str, r: Rect, gap: float) -> bool:
        rects = self.soffit if host == "soffit" else self.faces.get(host, [])
        return all(
            r[1] + gap <= q[0] or r[0] >= q[1] + gap or r[3] + gap <= q[2] or r[2] >= q[3] + gap
            for q in rects
        )

    def take(self, host: str, r: Rect) -> None:
        (self.soffit if host == "soffit" else self.faces.setdefault(host, [])).append(r)


def _place_star(
    rng: np.random.Generator,
    kind: str,
    area_m2: float,
    lay: _Layout,
    occ: _Occupancy,
    p: SoffitParams,
    *,
    what: str,
) -> tuple[FloatArray, FloatArray, float]:
    """Draw an outline of ``area_m2`` and a free place for it on the soffit panels; returns the
    centre (2,), outline (K, 2) and host half-size."""
    irregularity = p.spall_irregularity if kind == "spall" else 0.12
    shape = _star_outline(rng, area_m2, irregularity)
    areas = np.array([(r[1] - r[0]) * (r[3] - r[2]) for r in lay.panels])
    gap = p.defect_clearance_m
    for _ in range(8):
        half = float(np.abs(shape).max()) + gap
        for _ in range(200):
            x0, x1, y0, y1 = lay.panels[int(rng.choice(len(areas), p=areas / areas.sum()))]
            if x1 - x0 < 2 * (half + gap) or y1 - y0 < 2 * (half + gap):
                continue
            c = np.array(
                [
                    rng.uniform(x0 + half + gap, x1 - half - gap),
                    rng.uniform(y0 + half + gap, y1 - half - gap),
                ]
            )
            host = (c[0] - half, c[0] + half, c[1] - half, c[1] + half)
            if occ.free("soffit", host, gap):
                occ.take("soffit", host)
                return c, shape + c, half
        shape = shape * 0.9
    msg = (
        f"soffit: no free place left on the soffit for {what}; ask for fewer faults or fewer "
        "baseline defects"
    )
    raise InputError(msg)


def _place_crack(
    rng: np.random.Generator,
    lay: _Layout,
    occ: _Occupancy,
    p: SoffitParams,
    *,
    what: str,
) -> _Crack:
    """A crack polyline on a free part of the soffit or of a vertical face."""
    length = float(rng.uniform(*p.crack_length_range_m))
    width = math.exp(float(rng.uniform(*np.log(p.crack_width_range_m))))
    gap = p.defect_clearance_m
    soffit_faces = [
        _Face(
            f"panel{k}",
            "deck",
            np.array([0.0, 0.0, lay.soffit_z]),
            np.eye(3)[0],
            np.eye(3)[1],
            r,
            False,
        )
        for k, r in enumerate(lay.panels)
    ]
    first_vertical = bool(rng.random() < 0.5) and bool(lay.faces)
    for attempt in range(600):
        if attempt % 100 == 99:
            length *= 0.8
        vertical = first_vertical if attempt < 300 else not first_vertical and bool(lay.faces)
        pool = lay.faces if vertical else soffit_faces
        face = pool[int(rng.integers(len(pool)))]
        s0, s1, t0, t1 = face.rect
        n = max(3, math.ceil(length / p.crack_segment_m))
        heading = (
            rng.uniform(np.pi / 2 - 0.5, np.pi / 2 + 0.5) if vertical else rng.uniform(0, 2 * np.pi)
        )
        # a slow drift of the direction plus a jagged segment-to-segment jitter
        drift = np.cumsum(rng.normal(0.0, p.crack_drift_rad, n))
        turns = heading + drift + rng.normal(0.0, p.crack_wiggle_rad, n)
        steps = (length / n) * np.stack([np.cos(turns), np.sin(turns)], axis=1)
        start = np.array([rng.uniform(s0, s1), rng.uniform(t0, t1)])
        pts = np.concatenate([start[None], start + np.cumsum(steps, axis=0)])
        pad = max(p.crack_halo_width_m, 3 * width) / 2
        (a0, b0), (a1, b1) = pts.min(axis=0) - pad, pts.max(axis=0) + pad
        if a0 < s0 + gap or a1 > s1 - gap or b0 < t0 + gap or b1 > t1 - gap:
            continue
        host = face.name if vertical else "soffit"
        box = (float(a0), float(a1), float(b0), float(b1))
        if occ.free(host, box, gap):
            occ.take(host, box)
            return _Crack(face, pts, width, baseline=True)
    msg = f"soffit: no free place left for {what}; ask for fewer faults or fewer baseline defects"
    raise InputError(msg)


# --------------------------------------------------------------------------------------------
# build


def _resolve_params(params: SoffitParams | Mapping[str, Any] | None) -> SoffitParams:
    return resolve_params(SoffitParams, params, scene="soffit")


def _check(faults: Sequence[str], p: SoffitParams) -> None:
    check_faults(faults, FAULT_KINDS, scene="soffit")
    if p.structure not in ("garage", "bridge"):
        msg = f"soffit: unknown structure {p.structure!r}; use 'garage' or 'bridge'"
        raise InputError(msg)


def _xyz(a: Any) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


def _center(mesh: geo.Mesh) -> list[float]:
    v = mesh[0]
    return [float(x) for x in (v.min(axis=0) + v.max(axis=0)) / 2]


def build(
    *,
    seed: int = 0,
    faults: Sequence[str] = (),
    state: int = 0,
    params: SoffitParams | Mapping[str, Any] | None = None,
) -> Scene:
    """The soffit of ``seed`` at inspection ``state``, with the baseline defects plus one added
    defect per entry of ``faults`` (kinds from :data:`FAULT_KINDS`, repeats allowed).

    Deterministic: layout and baseline defects from ``np.random.default_rng(seed)``, the state's
    nuisance from ``default_rng([seed, state, 1])``, fault k of kind i from
    ``default_rng([seed, 2, i, k])``. Raises InputError for an unknown fault kind or structure,
    or when no free place is left for a defect.
    """
    p = _resolve_params(params)
    _check(faults, p)
    rng = np.random.default_rng(seed)
    lay = _garage(rng, p) if p.structure == "garage" else _bridge(rng, p)
    H = lay.soffit_z

    # defects: baseline from the site's stream, then faults from their own streams
    occ = _Occupancy()
    stars: list[_Star] = []
    cracks: list[_Crack] = []
    placed: list[_Star | _Crack] = []  # in placement order: defect ids follow it
    counts = {"spall": p.n_spalls, "delamination": p.n_delaminations, "crack": p.n_cracks}
    jobs: list[tuple[str, np.random.Generator, bool, str]] = []
    for kind in _PLACEMENT_ORDER:
        jobs.extend((kind, rng, True, f"baseline {kind} #{k + 1}") for k in range(counts[kind]))
    for kind in _PLACEMENT_ORDER:
        i = FAULT_KINDS.index(kind)
        for k in range(sum(1 for f in faults if f == kind)):
            jobs.append(
                (kind, np.random.default_rng([seed, 2, i, k]), False, f"fault {kind} #{k + 1}")
            )
    fault_id = 0
    for kind, r, baseline, what in jobs:
        fid = None if baseline else (fault_id := fault_id + 1)
        if kind == "crack":
            crack = _place_crack(r, lay, occ, p, what=what)
            crack.baseline, crack.fault_id = baseline, fid
            cracks.append(crack)
            placed.append(crack)
            continue
        if kind == "spall":
            area = math.exp(float(r.uniform(*np.log(p.spall_area_range_m2))))
            amount = float(r.uniform(*p.spall_depth_range_m))
            dt = 0.0
        else:
            area = math.exp(float(r.uniform(*np.log(p.delamination_area_range_m2))))
            amount = p.delamination_raise_m
            dt = float(r.uniform(*p.delamination_delta_t_range_c))
        c, outline, half = _place_star(r, kind, area, lay, occ, p, what=what)
        stars.append(_Star(kind, c, outline, half, amount, dt, baseline, fid))
        placed.append(stars[-1])

    # the state's nuisance
    srng = np.random.default_rng([seed, state, 1])
    ambient = p.ambient_temperature_c + float(srng.uniform(-p.ambient_jitter_c, p.ambient_jitter_c))
    humidity = float(
        np.clip(p.ambient_humidity + srng.uniform(-1, 1) * p.humidity_jitter, 0.05, 0.99)
    )

    # objects, in a fixed order
    parts = [
        *lay.parts_before_deck,
        _Part("deck", "deck", _deck_mesh(lay, stars, p), CONCRETE, p.soffit_offset_c),
        *lay.parts_after_deck,
    ]
    ids = {q.name: k + 1 for k, q in enumerate(parts)}
    objects = tuple(
        SceneObject(
            ids[q.name],
            q.name,
            q.label,
            np.ascontiguousarray(q.mesh[0], dtype=np.float64),
            np.ascontiguousarray(q.mesh[1], dtype=np.int32),
            q.material,
            ambient + q.offset_c,
        )
        for q in parts
    )
    deck_id = ids["deck"]
    floor_id = ids[lay.parts_before_deck[0].name]

    patches: list[SurfacePatch] = [
        SurfacePatch(
            floor_id,
            "polygon",
            polygon=tuple((x, y, 0.0) for x, y in ((a, c), (b, c), (b, e), (a, e))),
            rgb=PAINT_RGB,
            label="paint",
        )
        for a, b, c, e in lay.paint
    ]
    defects: list[Defect] = []
    truths: list[FaultTruth] = []

    def record(
        defect: Defect, position: FloatArray, params_: dict[str, Any], fid: int | None
    ) -> None:
        defects.append(defect)
        if fid is not None:
            truths.append(
                FaultTruth(
                    fid,
                    defect.kind,
                    defect.object_id,
                    _xyz(position),
                    {**params_, "defect_id": defect.defect_id},
                )
            )

    def emit_star(st: _Star) -> None:
        # outline3 seen from below (the visible side): clockwise in xy is counter-clockwise there
        outline3 = tuple((float(x), float(y), H) for x, y in st.outline[::-1])
        area = polygon_area_m2(outline3)
        (bx0, by0), (bx1, by1) = st.outline.min(axis=0), st.outline.max(axis=0)
        hull = _hull_area(st.outline)
        common = {
            "baseline": st.baseline,
            "fault_id": st.fault_id,
            "surface": "soffit",
            "center_m": [float(st.center[0]), float(st.center[1]), H],
            "hull_area_m2": hull,
            "bbox_width_m": float(min(bx1 - bx0, by1 - by0)),
            "bbox_length_m": float(max(bx1 - bx0, by1 - by0)),
            "bbox_area_m2": float((bx1 - bx0) * (by1 - by0)),
        }
        defect_id = len(defects) + 1
        if st.kind == "spall":
            volume = spall_volume_m3(area, st.amount_m, p.spall_edge_fraction)
            rebars = _rebar_lines(st, lay, p) if st.amount_m >= p.rebar_cover_m else []
            z_bottom = H + st.amount_m
            patches.append(
                SurfacePatch(
                    deck_id,
                    "polygon",
                    polygon=tuple((x, y, H + st.amount_m / 2) for x, y, _ in outline3),
                    edge_m=st.amount_m / 2,
                    rgb=p.spall_color_rgb,
                    rgb_alpha=p.spall_color_alpha,
                    label="spall",
                )
            )
            for seg in rebars:
                patches.append(
                    SurfacePatch(
                        deck_id,
                        "polyline",
                        polygon=tuple((float(x), float(y), z_bottom) for x, y in seg),
                        width_m=p.rebar_diameter_m,
                        rgb=p.rebar_rgb,
                        label="exposed_rebar",
                    )
                )
            exposed = float(sum(np.linalg.norm(seg[1] - seg[0]) for seg in rebars))
            extra = {
                **common,
                "volume_m3": volume,
                "edge_fraction": p.spall_edge_fraction,
                "exposed_rebar_m": exposed,
            }
            defect = Defect(
                defect_id,
                "spall",
                deck_id,
                outline3,
                area_m2=area,
                depth_m=st.amount_m,
                extra=extra,
            )
            deepest = np.array([st.center[0], st.center[1], z_bottom])
            record(
                defect,
                deepest,
                {"area_m2": area, "depth_m": st.amount_m, "volume_m3": volume},
                st.fault_id,
            )
        else:
            patches.append(
                SurfacePatch(
                    deck_id,
                    "polygon",
                    polygon=outline3,
                    delta_t_c=st.delta_t_c,
                    edge_m=p.delamination_edge_m,
                    rgb=p.delamination_rgb,
                    rgb_alpha=p.delamination_alpha,
                    label="delamination",
                )
            )
            extra = {
                **common,
                "raise_m": st.amount_m,
                "delta_t_c": st.delta_t_c,
                "edge_m": p.delamination_edge_m,
            }
            defect = Defect(defect_id, "delamination", deck_id, outline3, area_m2=area, extra=extra)
            record(
                defect,
                np.array([st.center[0], st.center[1], H]),
                {"area_m2": area, "delta_t_c": st.delta_t_c},
                st.fault_id,
            )

    def emit_crack(cr: _Crack) -> None:
        pts3 = cr.face.point(cr.points)
        line = tuple(_xyz(q) for q in pts3)
        length = polyline_length_m(pts3)
        halo = max(p.crack_halo_width_m, 3 * cr.width_m)
        object_id = ids[cr.face.object_name]
        patches.append(
            SurfacePatch(
                object_id,
                "polyline",
                polygon=line,
                width_m=halo,
                rgb=p.crack_halo_rgb,
                rgb_alpha=p.crack_halo_alpha,
                label="crack_halo",
            )
        )
        patches.append(
            SurfacePatch(
                object_id,
                "polyline",
                polygon=line,
                width_m=cr.width_m,
                rgb=p.crack_rgb,
                label="crack",
            )
        )
        (s0, t0), (s1, t1) = cr.points.min(axis=0), cr.points.max(axis=0)
        extra = {
            "baseline": cr.baseline,
            "fault_id": cr.fault_id,
            "surface": cr.face.name if cr.face.vertical else "soffit",
            "halo_width_m": halo,
            "bbox_width_m": float(min(s1 - s0, t1 - t0)),
            "bbox_length_m": float(max(s1 - s0, t1 - t0)),
            "bbox_area_m2": float((s1 - s0) * (t1 - t0)),
            "end_to_end_m": float(np.linalg.norm(pts3[-1] - pts3[0])),
        }
        defect = Defect(
            len(defects) + 1,
            "crack",
            object_id,
            line,
            length_m=length,
            width_m=cr.width_m,
            extra=extra,
        )
        record(defect, pts3.mean(axis=0), {"length_m": length, "width_m": cr.width_m}, cr.fault_id)

    for item in placed:
        if isinstance(item, _Star):
            emit_star(item)
        else:
            emit_crack(item)

    x0, x1, y0, y1 = lay.deck_rect
    if lay.structure == "garage":
        bounds = ((x0 + 0.3, y0 + 0.3, 0.0), (x1 - 0.3, y1 - 0.3, H - p.girder_depth_m))
    else:
        bounds = (
            (-8.0, y0 + p.abutment_thickness_m, 0.0),
            (x1 + 8.0, y1 - p.abutment_thickness_m, H),
        )
    metadata: dict[str, Any] = {
        "scene": NAME,
        "seed": int(seed),
        "state": int(state),
        "faults": list(faults),
        "structure": lay.structure,
        "params": dataclasses.asdict(p),
        "soffit_z_m": H,
        "floor_z_m": 0.0,
        "deck_instance_id": deck_id,
        "bays_m": list(lay.bays),
        "panels_m": [list(r) for r in lay.panels],
        "columns_m": [list(c) for c in lay.columns],
        "nominal_ambient": {
            "temperature_c": p.ambient_temperature_c,
            "humidity": p.ambient_humidity,
        },
        "objects": [
            {
                "instance_id": ids[q.name],
                "name": q.name,
                "label": q.label,
                "center_m": _center(q.mesh),
            }
            for q in parts
        ],
        "changed_object_ids": sorted({t.object_id for t in truths}),
        "route_waypoints_m": _densify(lay.route, p.route_spacing_m).tolist(),
    }
    return Scene(
        name=NAME,
        objects=objects,
        patches=tuple(patches),
        defects=tuple(defects),
        faults=tuple(truths),
        ambient_temperature_c=ambient,
        ambient_humidity=humidity,
        reflected_temperature_c=ambient + p.soffit_offset_c,
        lamp_rgb=(1.0, 1.0, 1.0),
        bounds_m=bounds,
        metadata=metadata,
    )


def _hull_area(xy: FloatArray) -> float:
    from scipy.spatial import ConvexHull

    return float(ConvexHull(xy).volume)


def _densify(corners: FloatArray, spacing_m: float) -> FloatArray:
    pts = [corners[:1]]
    for a, b in itertools.pairwise(corners):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing_m))
        pts.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(pts)


def route_waypoints(scene: Scene) -> FloatArray:
    """(K, 3) float64, map frame: floor points (z = 0) of the UGV's drive, every
    ``route_spacing_m``. Garage: down the middle of bay row 0 along x, across at the far end,
    back along bay row 1, and so on (Charron et al. Sec. 5.1.2: "drove straight down one of the
    bays, turned around, and returned"). Bridge: along the road on one side of the pier, round
    beyond the deck, back on the other side. The platform adds its base height; the upward
    sensors (Charron et al. Sec. 4.2) see the soffit."""
    return np.asarray(scene.metadata["route_waypoints_m"], dtype=np.float64)
