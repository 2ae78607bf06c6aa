"""Furnace: a floor of an anode baking furnace, its pits between flue walls (Basmaji et al.).

The site of Basmaji et al.'s drone survey: an open-top ring furnace floor with sections of pits.
Pits are 4.6 m deep (Fig. 1) rectangular cavities; the pits of a section lie side by side
between flue walls (where "flue-gas flows and combustion occurs", Sec. 1); header walls close
the sections. The flue walls' tops carry peepholes (the seed's pit-top segmentation finds them
as low-saturation circles, "at least one peephole in each flue wall, preferably two and, at
best, three", Sec. 2.5.1). A drone flies a zig-zag (Z) pattern over the floor filming it with
colour and depth cameras (Sec. 2.2–2.3, 3.2) and each pit is classified by its width between
the flue walls: normal 760–840 mm, narrow < 730 mm, wide > 900 mm (Sec. 1).

Geometry (map frame, metres, z up; the floor's top at z = 0). Pit ``(section j, index i)`` is
centred at ``(x_i, y_j)``; its length runs along y, its width (the distance between its two flue
walls) along x. Each pit is ONE open mesh (label ``pit``), normals into the cavity: a rim
strip around the opening at z = 0 (the edge of the flue-wall and header-wall tops), the four
walls down to z = −depth and the floor. The flue walls' central top strips (label
``flue_wall``, closed boxes with peephole patches), header-wall tops (``header_wall``) and the
surrounding walkway (``floor``) tile the rest of the z = 0 plane. So a deformed pit changes
exactly one object. Patches: each pit's rim takes the flue wall's colour and temperature
(``pit_rim``), its floor the packing coke's darker colour (``pit_bottom``); peepholes are dark
grey, hot disks on the flue-wall tops (``peephole``: patches, not cut holes).

Deformation (Basmaji et al. Sec. 1: flue walls deform with cyclic heating; the lab model's walls
"were thinned or thickened using paste", Sec. 2.4): each long wall face of a pit moves toward
the pit (narrowing) or away (widening) by ``A · sin(π t) · cos(π s / 2)``, t the position
along the pit (0..1, the header walls hold the ends), s the depth fraction (0 at the top,
1 at the floor, where the wall stands on the furnace floor). The width at mid-length is so
``w(s) = w0 − 2 A cos(π s / 2)``: the top is the most deformed level, what the drone's view
and the pit-top segmentation measure. Truth records the widths at the top, the thirds of the
height (the seed measures "the inner distance between the flue walls at each third of the
pit's height", Sec. 3.5) and the bottom; the pit's ``width_m`` is the top width at
mid-length, and its class follows from it.

Faults ``narrow_pit`` and ``wide_pit`` deform a chosen pit to a width drawn in the narrow
(660–720 mm) or wide (910–960 mm) range; without faults every pit has a normal width drawn in
760–840 mm from the seed. The layout (widths, positions) depends only on ``seed``; ``state``
changes the ambient air (±1 °C) and drifts the hot surfaces a little (the firing moves on).

Each fault is a :class:`FaultTruth` (``kind`` the fault kind, ``object_id`` the pit,
``position`` its centre at z = 0) with ``params``: ``class`` (= kind), ``pit_id`` (its defect id),
``nominal_width_m``, ``width_m``, ``bulge_m``, ``widths_m``, ``width_class``.

``Scene.defects`` holds one :class:`Defect` per pit (kind ``pit``): ``width_m`` (top width,
mid-length), ``length_m``, ``depth_m``, ``area_m2`` and ``outline`` (the opening at z = 0), and
``extra``: ``class`` (``normal``/``narrow``/``wide``/``unclassified`` for widths between the
classes), ``widths_m`` (``{"top", "third_1", "third_2", "bottom"}``), ``nominal_width_m``,
``bulge_m`` (A, positive narrowing), ``section``, ``index``, ``center_m``.

``Scene.metadata`` keys (JSON-ready): ``scene``, ``seed``, ``state``, ``faults``, ``params``;
``width_classes_m`` (``{"normal": [0.76, 0.84], "narrow_below": 0.73, "wide_above": 0.90}``);
``pits`` (per pit: ``pit_id`` (= defect id), ``object_id``, ``name``, ``section``, ``index``,
``center_m``, ``width_m``, ``class``, ``widths_m``); ``peepholes`` (``object_id``,
``center_m``, ``radius_m``); ``survey`` (``{"altitude_m", "lane_spacing_m", "pattern"}``,
a suggestion for the drone); ``objects`` (``instance_id``, ``name``, ``label``);
``route_waypoints_m``, ``capture_poses``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.errors import InputError
from anomap.sim import geometry as geo
from anomap.sim.scene import Defect, FaultTruth, Material, Scene, SceneObject, SurfacePatch
from anomap.sim.scenes._params import check_faults, resolve_params

FloatArray = NDArray[np.float64]

NAME = "furnace"
FAULT_KINDS: tuple[str, ...] = ("narrow_pit", "wide_pit")
#: Basmaji et al. Sec. 2.2, 3.2: an autonomous zig-zag flight over the whole floor.
DEFAULT_PLATFORM = "drone_lawnmower"
#: Basmaji et al. Sec. 3.1: a RealSense D435 (depth + RGB) and a DJI Osmo (RGB) film the floor; VIO
#: (IMU + cameras) localises the drone (Sec. 2.2). "depth_l515" is the nearest depth model the
#: simulator has (there is no D435 kind).
DEFAULT_SENSORS: tuple[str, ...] = ("rgb", "depth_l515", "imu")

#: Pit width classes, m (Basmaji et al. Sec. 1: "Pits with a width of 760–840 mm are normal, <730 mm
#: are narrow, and > 900 mm are wide").
NORMAL_WIDTH_M = (0.760, 0.840)
NARROW_BELOW_M = 0.730
WIDE_ABOVE_M = 0.900


def width_class(width_m: float) -> str:
    """``normal``, ``narrow``, ``wide`` by Basmaji et al.'s criteria, ``unclassified`` between
    them."""
    if width_m < NARROW_BELOW_M:
        return "narrow"
    if width_m > WIDE_ABOVE_M:
        return "wide"
    if NORMAL_WIDTH_M[0] <= width_m <= NORMAL_WIDTH_M[1]:
        return "normal"
    return "unclassified"


@dataclass(frozen=True)
class FurnaceParams:
    """Sizes and temperatures of the furnace floor (Basmaji et al. where they give them)."""

    sections: int = 6
    pits_per_section: int = 8
    """48 pits: "three furnace floors, each with 48 pits" (Sec. 3.1)."""
    pit_depth_m: float = 4.6
    """Fig. 1: "4.6 m deep pits"."""
    pit_length_m: float = 4.5
    """Not in the seed's text (Fig. 15b has the drawing): a typical anode pit length."""
    normal_width_m: tuple[float, float] = NORMAL_WIDTH_M
    """Widths of healthy pits, drawn uniformly (Sec. 1; the seed's example pit is 800 mm,
    Sec. 3.6)."""
    narrow_width_m: tuple[float, float] = (0.660, 0.720)
    wide_width_m: tuple[float, float] = (0.910, 0.960)
    """Widths a ``narrow_pit`` / ``wide_pit`` fault deforms a pit to: clearly inside the classes."""
    flue_wall_pitch_m: float = 1.40
    """Centre-to-centre spacing of the flue walls: pit width + flue wall (not in the text)."""
    flue_top_width_m: float = 0.30
    """The flue wall's central top strip (object ``flue_wall``) carrying the peepholes; the rest
    of the wall's top is the pits' rims."""
    header_width_m: float = 0.60
    """Header (cross) walls between sections: their top strip."""
    rim_end_m: float = 0.10
    """Rim at the pits' ends (the header walls' edges)."""
    walkway_m: float = 1.5
    """The floor around the pit grid."""
    cover_depth_m: float = 0.4
    """Depth of the flue/header top boxes (their sides are hidden under the rims)."""
    peepholes_per_wall: int = 3
    """Per flue wall per section (Sec. 2.5.1: "at best, three")."""
    peephole_radius_m: float = 0.06
    """Not in the seed: a 120 mm peephole."""
    segments_along: int = 16
    segments_across: int = 4
    depth_levels: int = 6
    """Pit mesh resolution: along the pit (even, so mid-length is a vertex), across its ends,
    and depth levels (a multiple of 3, so the thirds are vertex rings)."""
    ambient_temperature_c: float = 45.0
    """Fig. 1: "an ambient temperature up to 80 °C"; a cooler working day."""
    ambient_humidity: float = 0.20
    flue_wall_temperature_c: float = 95.0
    header_wall_temperature_c: float = 85.0
    pit_temperature_c: float = 70.0
    floor_temperature_c: float = 55.0
    peephole_delta_t_c: float = 250.0
    """Temperatures are not in the seed: a section after firing, the flue still hot behind its
    peepholes."""
    ambient_jitter_c: float = 1.0
    humidity_jitter: float = 0.03
    drift_sigma_c: float = 1.0
    """State-to-state nuisance (uniform ± ambient; normal σ drift of each hot surface)."""
    survey_altitude_m: float = 1.5
    """Basmaji et al. Sec. 3.2: "We set the drone to fly at a 1.5 m altitude in all patterns"."""
    lane_spacing_m: float = 1.4
    """Zig-zag lane spacing for :func:`route_waypoints`: one lane per flue-wall pitch."""


# --------------------------------------------------------------------------------------------
# materials: refractory brick is a saturated red-brown, peepholes dark and grey (low saturation,
# Sec. 2.5.1), the pits' walls and bottom a darker, dusty brown (the bottom "similar-color to
# wall pixels", Sec. 2.5); each pit's rim (the walls' top) gets the flue wall's colour and
# temperature by a polygon patch, so the visible wall top ends at the opening

REFRACTORY = Material("refractory_brick", (0.58, 0.32, 0.18), "brick", 0.12, 0.2, 0.85, 0.45)
HEADER = Material("header_refractory", (0.52, 0.33, 0.22), "brick", 0.12, 0.2, 0.85, 0.45)
PIT_LINING = Material("pit_lining_dusty", (0.42, 0.28, 0.19), "brick", 0.12, 0.25, 0.88, 0.35)
WALKWAY = Material("walkway_concrete", (0.45, 0.43, 0.40), "concrete", 0.03, 0.15, 0.92, 0.45)
PEEPHOLE_RGB = (0.10, 0.10, 0.10)
PIT_BOTTOM_RGB = (0.32, 0.24, 0.18)


# --------------------------------------------------------------------------------------------
# helpers


def _xyz(a: Any) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in np.asarray(a, dtype=np.float64).ravel())
    return x, y, z


def _list(a: Any) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=np.float64).ravel()]


def _resolve_params(params: FurnaceParams | Mapping[str, Any] | None) -> FurnaceParams:
    return resolve_params(FurnaceParams, params, scene=NAME)


def _check_faults(faults: Sequence[str]) -> None:
    check_faults(faults, FAULT_KINDS, scene=NAME)


def bulge_profile(s: Any) -> FloatArray:
    """The deformation's depth profile ``cos(π s / 2)``: 1 at the top (s = 0), 0 at the floor."""
    return np.asarray(np.cos(0.5 * np.pi * np.asarray(s, dtype=np.float64)))


def pit_widths_m(nominal_width_m: float, bulge_m: float) -> dict[str, float]:
    """Widths at mid-length at the top, the two thirds of the height and the bottom."""
    levels = {"top": 0.0, "third_1": 1.0 / 3.0, "third_2": 2.0 / 3.0, "bottom": 1.0}
    return {k: float(nominal_width_m - 2.0 * bulge_m * bulge_profile(s)) for k, s in levels.items()}


def _ring(
    half_x: float, half_y: float, n_along: int, n_across: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A rectangle's boundary, counter-clockwise from above, from (−hx, −hy): (M, 2) points,
    (M,) the along-pit fraction t (0..1) of each point, (M,) the side (−1: x = −hx face,
    +1: x = +hx face, 0: an end)."""
    pts, t, side = [], [], []
    for k in range(n_across):  # y = −hy, x rising
        pts.append((-half_x + 2 * half_x * k / n_across, -half_y))
        t.append(0.0)
        side.append(0.0)
    for k in range(n_along):  # x = +hx, y rising
        pts.append((half_x, -half_y + 2 * half_y * k / n_along))
        t.append(k / n_along)
        side.append(1.0 if k > 0 else 0.0)
    for k in range(n_across):  # y = +hy, x falling
        pts.append((half_x - 2 * half_x * k / n_across, half_y))
        t.append(1.0)
        side.append(0.0)
    for k in range(n_along):  # x = −hx, y falling
        pts.append((-half_x, half_y - 2 * half_y * k / n_along))
        t.append(1.0 - k / n_along)
        side.append(-1.0 if k > 0 else 0.0)
    return (
        np.asarray(pts, dtype=np.float64),
        np.asarray(t, dtype=np.float64),
        np.asarray(side, dtype=np.float64),
    )


def pit_mesh(
    center_xy: tuple[float, float],
    *,
    width_m: float,
    length_m: float,
    depth_m: float,
    cell_half_m: tuple[float, float],
    bulge_m: float = 0.0,
    n_along: int = 16,
    n_across: int = 4,
    depth_levels: int = 6,
) -> geo.Mesh:
    """One pit as an open mesh, normals into the cavity (up on the rim and the floor).

    Rings of the same parametrisation, top to bottom: the rim's outer edge (the cell of half
    sizes ``cell_half_m`` at z = 0), the opening's edge (z = 0), ``depth_levels`` rings down to
    z = −depth; consecutive rings are joined by quads, the floor is a fan. The long faces
    (x = ±width/2) are moved toward the pit by ``bulge_m · sin(π t) · cos(π s / 2)``.
    Triangles: 2 M (depth_levels + 1) + M with M = 2 (n_along + n_across).
    """
    cx, cy = center_xy
    hx, hy = width_m / 2.0, length_m / 2.0
    outer, _, _ = _ring(cell_half_m[0], cell_half_m[1], n_along, n_across)
    base, t, side = _ring(hx, hy, n_along, n_across)
    rings = [np.column_stack([outer, np.zeros(len(outer))])]
    for s in np.linspace(0.0, 1.0, depth_levels + 1):
        xy = base.copy()
        xy[:, 0] -= side * bulge_m * np.sin(np.pi * t) * bulge_profile(s)
        rings.append(np.column_stack([xy, np.full(len(xy), -depth_m * s)]))
    m = len(base)
    verts = np.concatenate([*rings, [[0.0, 0.0, -depth_m]]])
    verts[:, 0] += cx
    verts[:, 1] += cy
    i = np.arange(m)
    j = (i + 1) % m
    faces = []
    for r in range(len(rings) - 1):
        a, b = r * m, (r + 1) * m
        faces.append(np.stack([a + i, a + j, b + j], axis=1))
        faces.append(np.stack([a + i, b + j, b + i], axis=1))
    last, center = (len(rings) - 1) * m, len(verts) - 1
    faces.append(np.stack([np.full(m, center), last + i, last + j], axis=1))
    return verts, np.concatenate(faces).astype(np.int32)


# --------------------------------------------------------------------------------------------
# the builder


def _grid(p: FurnaceParams) -> tuple[FloatArray, FloatArray, float]:
    """Pit centres along x (pits_per_section,), along y (sections,), and the section pitch."""
    xs = (np.arange(p.pits_per_section, dtype=np.float64) + 0.5) * p.flue_wall_pitch_m
    pitch_y = p.pit_length_m + 2 * p.rim_end_m + p.header_width_m
    ys = (np.arange(p.sections, dtype=np.float64) + 0.5) * pitch_y
    return xs, ys, pitch_y


def build(
    *,
    seed: int = 0,
    faults: Sequence[str] = (),
    state: int = 0,
    params: FurnaceParams | Mapping[str, Any] | None = None,
) -> Scene:
    """The furnace floor of ``seed`` at inspection ``state`` with ``faults`` (``narrow_pit``,
    ``wide_pit``; repeats allowed, each on a different pit) applied.

    Deterministic: layout (pit widths) from ``np.random.default_rng(seed)``, nuisance from
    ``default_rng([seed, state])``, fault k from ``default_rng([seed, state, 1, k])``.
    """
    p = _resolve_params(params)
    _check_faults(faults)
    if p.segments_along % 2 or p.depth_levels % 3:
        msg = "FurnaceParams: segments_along must be even and depth_levels a multiple of 3"
        raise InputError(msg)
    rng = np.random.default_rng(seed)
    xs, ys, pitch_y = _grid(p)
    n_pits = p.sections * p.pits_per_section
    nominal = rng.uniform(*p.normal_width_m, n_pits)  # section-major: pit k = j * n + i
    max_width = max(p.normal_width_m[1], p.wide_width_m[1])
    cell_hx = (p.flue_wall_pitch_m - p.flue_top_width_m) / 2
    cell_hy = p.pit_length_m / 2 + p.rim_end_m
    if cell_hx - max_width / 2 < 0.02:
        msg = "FurnaceParams: flue_wall_pitch_m - flue_top_width_m must exceed the widest pit"
        raise InputError(msg)

    # faults: which pits, how much
    bulge = np.zeros(n_pits)
    truths: list[FaultTruth] = []
    used: set[int] = set()
    for k, kind in enumerate(faults):
        frng = np.random.default_rng([seed, state, 1, k])
        free = [q for q in range(n_pits) if q not in used]
        if not free:
            msg = f"no pit left for fault {kind!r}: ask for at most {n_pits} faults"
            raise InputError(msg)
        q = free[int(frng.integers(len(free)))]
        used.add(q)
        target = float(
            frng.uniform(*(p.narrow_width_m if kind == "narrow_pit" else p.wide_width_m))
        )
        bulge[q] = (nominal[q] - target) / 2.0
        truths.append(
            FaultTruth(
                k + 1,
                kind,
                -1,  # filled in below, once ids are known
                (0.0, 0.0, 0.0),
                {
                    "class": kind,
                    "pit": q,
                    "nominal_width_m": float(nominal[q]),
                    "width_m": target,
                    "bulge_m": float(bulge[q]),
                    "widths_m": pit_widths_m(float(nominal[q]), float(bulge[q])),
                    "width_class": width_class(target),
                },
            )
        )

    # the state's air and drift
    srng = np.random.default_rng([seed, state])
    d_ambient = float(srng.uniform(-p.ambient_jitter_c, p.ambient_jitter_c))
    d_humidity = float(srng.uniform(-p.humidity_jitter, p.humidity_jitter))
    n_objects = 1 + (p.pits_per_section + 1) + (p.sections + 1) + n_pits
    drift = srng.normal(0.0, p.drift_sigma_c, n_objects)
    ambient_c = p.ambient_temperature_c + d_ambient

    objects: list[SceneObject] = []
    patches: list[SurfacePatch] = []

    def add(name: str, label: str, mesh: geo.Mesh, material: Material, temp_c: float) -> int:
        iid = len(objects) + 1
        v, tri = mesh
        temp = temp_c + d_ambient + float(drift[iid - 1])
        objects.append(
            SceneObject(
                iid,
                name,
                label,
                np.ascontiguousarray(v, np.float64),
                np.ascontiguousarray(tri, np.int32),
                material,
                float(temp),
            )
        )
        return iid

    # the z = 0 plane: walkway frame, flue-wall strips, header strips, pit rims
    x_lo = -p.flue_top_width_m / 2
    x_hi = p.pits_per_section * p.flue_wall_pitch_m + p.flue_top_width_m / 2
    y_lo = -p.header_width_m / 2
    y_hi = p.sections * pitch_y + p.header_width_m / 2
    d, wk = p.cover_depth_m, p.walkway_m
    frame = [
        geo.box(((x_lo + x_hi) / 2, y_lo - wk / 2, -d / 2), (x_hi - x_lo + 2 * wk, wk, d)),
        geo.box(((x_lo + x_hi) / 2, y_hi + wk / 2, -d / 2), (x_hi - x_lo + 2 * wk, wk, d)),
        geo.box((x_lo - wk / 2, (y_lo + y_hi) / 2, -d / 2), (wk, y_hi - y_lo, d)),
        geo.box((x_hi + wk / 2, (y_lo + y_hi) / 2, -d / 2), (wk, y_hi - y_lo, d)),
    ]
    add("walkway", "floor", geo.merge(frame), WALKWAY, p.floor_temperature_c)

    peepholes: list[dict[str, Any]] = []
    flue_temps: list[float] = []
    for f in range(p.pits_per_section + 1):
        xf = f * p.flue_wall_pitch_m
        mesh = geo.box((xf, (y_lo + y_hi) / 2, -d / 2), (p.flue_top_width_m, y_hi - y_lo, d))
        iid = add(f"flue_wall_{f:02d}", "flue_wall", mesh, REFRACTORY, p.flue_wall_temperature_c)
        flue_temps.append(objects[-1].temperature_c)
        for yc in ys:
            for u in np.linspace(-1, 1, p.peepholes_per_wall + 2)[1:-1]:
                c = (float(xf), float(yc + u * p.pit_length_m * 0.35), 0.0)
                patches.append(
                    SurfacePatch(
                        iid,
                        "disk",
                        center=c,
                        radius_m=p.peephole_radius_m,
                        delta_t_c=p.peephole_delta_t_c,
                        rgb=PEEPHOLE_RGB,
                        label="peephole",
                    )
                )
                peepholes.append(
                    {"object_id": iid, "center_m": list(c), "radius_m": p.peephole_radius_m}
                )

    gap = p.flue_wall_pitch_m - p.flue_top_width_m
    for h in range(p.sections + 1):
        yh = h * pitch_y
        mesh = geo.merge([geo.box((float(x), yh, -d / 2), (gap, p.header_width_m, d)) for x in xs])
        add(f"header_wall_{h:02d}", "header_wall", mesh, HEADER, p.header_wall_temperature_c)

    pit_ids: list[int] = []
    defects: list[Defect] = []
    pits_meta: list[dict[str, Any]] = []
    for j, yc in enumerate(ys):
        for i, xc in enumerate(xs):
            q = j * p.pits_per_section + i
            mesh = pit_mesh(
                (float(xc), float(yc)),
                width_m=float(nominal[q]),
                length_m=p.pit_length_m,
                depth_m=p.pit_depth_m,
                cell_half_m=(cell_hx, cell_hy),
                bulge_m=float(bulge[q]),
                n_along=p.segments_along,
                n_across=p.segments_across,
                depth_levels=p.depth_levels,
            )
            iid = add(f"pit_s{j}_p{i}", "pit", mesh, PIT_LINING, p.pit_temperature_c)
            pit_ids.append(iid)
            hx, hy, z_b = float(nominal[q]) / 2, p.pit_length_m / 2, -p.pit_depth_m
            bottom = tuple(
                (float(xc + sx * hx), float(yc + sy * hy), z_b)
                for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))
            )
            patches.append(
                SurfacePatch(
                    iid,
                    "polygon",
                    polygon=bottom,
                    rgb=PIT_BOTTOM_RGB,
                    rgb_alpha=0.8,
                    label="pit_bottom",
                )
            )
            # the rim is the flue/header walls' top: their colour and temperature
            rim = tuple(
                (float(xc + sx * cell_hx), float(yc + sy * cell_hy), 0.0)
                for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))
            )
            patches.append(
                SurfacePatch(
                    iid,
                    "polygon",
                    polygon=rim,
                    delta_t_c=(flue_temps[i] + flue_temps[i + 1]) / 2 - objects[-1].temperature_c,
                    rgb=REFRACTORY.albedo_rgb,
                    label="pit_rim",
                )
            )
            widths = pit_widths_m(float(nominal[q]), float(bulge[q]))
            m = 2 * (p.segments_along + p.segments_across)
            opening = mesh[0][m : 2 * m]  # the second ring: the opening's edge at z = 0
            ox, oy = opening[:, 0], opening[:, 1]
            area = 0.5 * abs(float(np.dot(ox, np.roll(oy, -1)) - np.dot(oy, np.roll(ox, -1))))
            cls = width_class(widths["top"])
            center = [float(xc), float(yc), 0.0]
            defects.append(
                Defect(
                    q + 1,
                    "pit",
                    iid,
                    tuple(_xyz(pt) for pt in opening),
                    area_m2=area,
                    length_m=p.pit_length_m,
                    width_m=widths["top"],
                    depth_m=p.pit_depth_m,
                    extra={
                        "class": cls,
                        "widths_m": widths,
                        "nominal_width_m": float(nominal[q]),
                        "bulge_m": float(bulge[q]),
                        "section": j,
                        "index": i,
                        "center_m": center,
                    },
                )
            )
            pits_meta.append(
                {
                    "pit_id": q + 1,
                    "object_id": iid,
                    "name": f"pit_s{j}_p{i}",
                    "section": j,
                    "index": i,
                    "center_m": center,
                    "width_m": widths["top"],
                    "class": cls,
                    "widths_m": widths,
                }
            )

    truths = [
        dataclasses.replace(
            t,
            object_id=pit_ids[t.params["pit"]],
            position=_xyz(pits_meta[t.params["pit"]]["center_m"]),
            params={
                **{k: v for k, v in t.params.items() if k != "pit"},
                "pit_id": t.params["pit"] + 1,
            },
        )
        for t in truths
    ]
    metadata: dict[str, Any] = {
        "scene": NAME,
        "seed": int(seed),
        "state": int(state),
        "faults": list(faults),
        "params": dataclasses.asdict(p),
        "width_classes_m": {
            "normal": list(NORMAL_WIDTH_M),
            "narrow_below": NARROW_BELOW_M,
            "wide_above": WIDE_ABOVE_M,
        },
        "pits": pits_meta,
        "peepholes": peepholes,
        "survey": {
            "altitude_m": p.survey_altitude_m,
            "lane_spacing_m": p.lane_spacing_m,
            "pattern": "Z",
            "surface_z_m": 0.0,
        },
        "objects": [
            {"instance_id": o.instance_id, "name": o.name, "label": o.label} for o in objects
        ],
    }
    scene = Scene(
        name=NAME,
        objects=tuple(objects),
        patches=tuple(patches),
        defects=tuple(defects),
        faults=tuple(truths),
        ambient_temperature_c=ambient_c,
        ambient_humidity=float(np.clip(p.ambient_humidity + d_humidity, 0.05, 0.99)),
        reflected_temperature_c=ambient_c,
        lamp_rgb=(1.0, 1.0, 1.0),
        bounds_m=((x_lo - wk, y_lo - wk, 0.0), (x_hi + wk, y_hi + wk, 6.0)),  # floor top: z = 0
        metadata=metadata,
    )
    metadata["route_waypoints_m"] = route_waypoints(scene).tolist()
    metadata["capture_poses"] = capture_poses(scene).tolist()
    return scene


def route_waypoints(scene: Scene) -> FloatArray:
    """(K, 3) float64, map frame: the turn points of a zig-zag (Z) pattern over the pit grid
    at the surveyed surface's height (z = 0): lanes along y (the pits' length) every
    ``lane_spacing_m``, the first flown north (+y), then east, then south (Basmaji et al. Fig. 17).
    ``drone_lawnmower`` flies over their bounding rectangle at its altitude above this surface
    (``metadata["survey"]`` suggests the seed's 1.5 m)."""
    prm = scene.metadata["params"]
    pitch_y = prm["pit_length_m"] + 2 * prm["rim_end_m"] + prm["header_width_m"]
    x0 = -prm["flue_top_width_m"] / 2
    x1 = prm["pits_per_section"] * prm["flue_wall_pitch_m"] + prm["flue_top_width_m"] / 2
    y0 = -prm["header_width_m"] / 2
    y1 = prm["sections"] * pitch_y + prm["header_width_m"] / 2
    n = max(2, math.ceil((x1 - x0) / prm["lane_spacing_m"] - 1e-9) + 1)
    pts = []
    for k, x in enumerate(np.linspace(x0, x1, n)):
        ends = (y0, y1) if k % 2 == 0 else (y1, y0)
        pts.extend([(x, ends[0], 0.0), (x, ends[1], 0.0)])
    return np.asarray(pts, dtype=np.float64)


def capture_poses(scene: Scene) -> FloatArray:
    """(K, 4, 4) float64 ``T_map_base`` of the drone hovering over each pit's centre at the
    survey altitude, level, x axis north (+y; the lanes' direction). REP 103: x forward, y left,
    z up; the cameras look down through the rig's extrinsics."""
    alt = float(scene.metadata["survey"]["altitude_m"])
    R = geo.rotation_z(math.pi / 2)
    out = []
    for pit in scene.metadata["pits"]:
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = [pit["center_m"][0], pit["center_m"][1], alt]
        out.append(T)
    return np.asarray(out, dtype=np.float64).reshape(-1, 4, 4)
