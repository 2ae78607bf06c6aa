"""End to end on synthetic captures: alignment, identities, η, ΔD, ΔT (STF-Inspector Fig. 7)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from tests.change.synth import BAR_ID, BOX_ID, pose, red_box_model, render

from anomap.change.associate import (
    GlobalCloud,
    global_cloud,
    global_transform,
    vote_evidence,
    vote_identities,
)
from anomap.change.config import AssociationConfig, ChangeConfig, FeatureConfig, SegmenterConfig
from anomap.change.extract import prepare_inspection, sample_features

VIEWS = [pose(0.0, 0.0, 0.0), pose(-0.3, 0.0, 8.0), pose(0.3, 0.05, -8.0)]
CFG = ChangeConfig(
    features=FeatureConfig(
        pixel_stride=1,
        object_voxel_m=0.01,
        min_points=50,
        ring_width_px=2,
        edge_px=1,
        max_spacing_m=0.03,
    ),
    association=AssociationConfig(global_voxel_m=0.04),
    segmenter=SegmenterConfig(min_pixels=10),
)


def _inspection(seed: int, **kw: object) -> list:
    return [render(T_map_cam=T, seed=seed * 10 + k, **kw) for k, T in enumerate(VIEWS)]


@pytest.fixture(scope="module")
def baselines() -> list:
    return [prepare_inspection(_inspection(s), CFG, name=f"b{s}") for s in (1, 2)]


def test_unchanged_sample_reads_no_change(baselines: list) -> None:
    test = prepare_inspection(_inspection(7), CFG)
    fv = sample_features(test, baselines, CFG).features
    assert fv.eta == 0.0
    assert fv.delta_d_raw_m < 0.005
    assert fv.delta_d_plane_excess_m < 0.002
    assert abs(fv.delta_t_rel_c) < 0.1
    assert fv.n_baselines == 2


def test_box_moved_15_mm_toward_the_camera(baselines: list) -> None:
    test = prepare_inspection(_inspection(8, box_offset_m=(0.0, 0.0, -0.015)), CFG)
    sf = sample_features(test, baselines, CFG, keep_objects=True)
    box = [o for o in sf.objects if o.test_id == BOX_ID]
    assert len(box) == 2
    for o in box:
        assert o.baseline_id == BOX_ID
        assert o.distance_m == pytest.approx(0.015, abs=0.004)
    assert sf.features.delta_d_raw_m == pytest.approx(0.015, abs=0.004)
    assert sf.features.delta_d_excess_m == pytest.approx(0.015, abs=0.005)
    # the box's front face moved along its normal: point to plane reads the shift itself
    assert sf.features.delta_d_plane_excess_m == pytest.approx(0.015, abs=0.003)
    # the Hausdorff distance of the same pair is at least as large
    assert sf.features.delta_h_m >= sf.features.delta_d_raw_m


def test_foreign_object_is_missing_in_the_baselines(baselines: list) -> None:
    test = prepare_inspection(_inspection(9, bar=True), CFG)
    sf = sample_features(test, baselines, CFG, keep_objects=True)
    assert BAR_ID in test.objects
    assert all(o.test_id != BAR_ID for o in sf.objects)  # no baseline match
    n = sf.features.n_objects
    assert sf.features.eta == pytest.approx(1.0 / n)


def test_foreign_bar_lying_on_a_surface_is_missing_in_the_baselines(baselines: list) -> None:
    # its points are within the depth tolerance of the wall it lies on, so they vote for the
    # wall; with one labeller for all inspections, its id never seen in a baseline decides
    test = prepare_inspection(_inspection(11, flat_bar=True), CFG)
    assert BAR_ID in test.objects
    assert all(BAR_ID not in b.present_ids for b in baselines)
    fv = sample_features(test, baselines, CFG).features
    assert fv.eta == pytest.approx(1.0 / fv.n_objects)


def test_leak_cools_the_object_against_its_ring(baselines: list) -> None:
    test = prepare_inspection(_inspection(10, leak_c=-3.0), CFG)
    fv = sample_features(test, baselines, CFG).features
    # a patch 3 K colder: its neighbourhood departs from its surroundings, in the same 3D spot
    assert fv.delta_t_spot_c < -1.0
    assert fv.delta_t_rel_c < -0.8  # half the box cooled: the mean moves by ~half
    assert fv.delta_t_spot_z < -5


def test_ambient_change_cancels_in_the_relative_difference(baselines: list) -> None:
    test = prepare_inspection(_inspection(11, ambient_c=26.0, humidity=0.6), CFG)
    fv = sample_features(test, baselines, CFG).features
    assert fv.delta_te_c == pytest.approx(2.0)
    assert fv.delta_he == pytest.approx(0.1)
    assert abs(fv.delta_t_rel_c) < 0.1
    assert fv.delta_t_abs_c == pytest.approx(2.0, abs=0.1)


def test_icp_recovers_a_localisation_error() -> None:
    rng = np.random.default_rng(0)
    # a corner of three planes (enough to constrain all six degrees of freedom)
    g = rng.uniform(0, 2, (3000, 2))
    planes = [
        np.c_[g, np.zeros(3000)],
        np.c_[g[:, 0], np.zeros(3000), g[:, 1]],
        np.c_[np.zeros(3000), g],
    ]
    pts = np.concatenate(planes)
    cfg = AssociationConfig(global_voxel_m=0.03)
    base = global_cloud(pts, cfg)
    T_err = np.eye(4)
    T_err[:3, 3] = [0.02, -0.015, 0.01]
    test = GlobalCloud(base.points @ np.eye(3) + T_err[:3, 3], base.normals)
    al = global_transform(test, base, cfg)
    assert al.ok
    assert np.allclose(al.T_base_test[:3, 3], -T_err[:3, 3], atol=0.003)
    assert global_transform(test, base, cfg.model_copy(update={"global_alignment": "poses"})).ok


def test_vote_identities_through_the_baseline_views() -> None:
    base = _inspection(3)
    box_pts = np.array([[0.0, 0.0, 1.75], [0.1, 0.1, 1.75]])  # on the box's front face
    air = np.array([[0.0, 0.0, 1.2]])  # where the baseline saw through to the box
    ids = vote_identities(
        [box_pts, air], np.eye(4), base, depth_tolerance_m=0.05, min_vote_fraction=0.3
    )
    assert ids == [BOX_ID, None]


def test_a_baseline_mask_without_depth_is_evidence_only_when_asked() -> None:
    # the baseline's depth camera returned nothing where the box is (a tile at a grazing
    # angle), but its mask shows the box there: with colour masks the place was seen
    base = [dataclasses.replace(c, depth_m=np.full_like(c.depth_m, np.nan)) for c in _inspection(3)]
    box_pts = np.array([[0.0, 0.0, 1.75], [0.1, 0.1, 1.75]])
    kw = {"depth_tolerance_m": 0.05, "min_vote_fraction": 0.3}
    ids, evidence = vote_evidence([box_pts], np.eye(4), base, **kw)
    assert ids == [None] and evidence == [0]
    ids, evidence = vote_evidence([box_pts], np.eye(4), base, masks_without_depth=True, **kw)
    assert ids == [None]  # no votes without depth: the mask is evidence, not a match
    assert evidence[0] == 2 * len(base)


def test_geometric_segmenter_and_reprojection_find_the_foreign_object() -> None:
    cfg = CFG.model_copy(
        update={
            "segmenter": SegmenterConfig(
                source="geometric",
                min_pixels=10,
                stride=1,
                cluster_eps_m=0.1,
                cluster_min_points=4,
                plane_min_fraction=0.1,
            ),
            "association": AssociationConfig(global_voxel_m=0.04, identity="reprojection"),
        }
    )
    base = [prepare_inspection(_inspection(1)[:1], cfg)]
    same = sample_features(prepare_inspection(_inspection(5)[:1], cfg), base, cfg).features
    bar = sample_features(prepare_inspection(_inspection(6, bar=True)[:1], cfg), base, cfg)
    assert same.eta == 0.0
    assert bar.features.eta > 0.0


def test_an_onnx_segmenter_on_the_colour_images_measures_the_moved_box(tmp_path: Path) -> None:
    spec = red_box_model(tmp_path)
    h, w = render().shape
    cfg = CFG.model_copy(
        update={"segmenter": SegmenterConfig(source="onnx", model=spec, min_pixels=10)}
    )
    assert not cfg.shared_ids  # the model's ids are per capture: identity by reprojection

    def coloured(caps: list) -> list:
        out = []
        for c in caps:
            rgb = np.full((h, w, 3), 40, dtype=np.uint8)
            rgb[c.instance_mask == BOX_ID, 0] = 255  # a red box
            out.append(
                dataclasses.replace(
                    c, rgb=rgb, rgb_camera=c.depth_camera, T_map_rgb=c.T_map_cam, instance_mask=None
                )
            )
        return out

    base = [prepare_inspection(coloured(_inspection(s)), cfg, name=f"b{s}") for s in (1, 2)]
    assert {o.label for o in base[0].objects.values()} == {"box"}
    same = sample_features(prepare_inspection(coloured(_inspection(7)), cfg), base, cfg)
    moved = prepare_inspection(coloured(_inspection(8, box_offset_m=(0.0, 0.0, -0.015))), cfg)
    sf = sample_features(moved, base, cfg)
    assert same.features.delta_d_raw_m < 0.005
    assert sf.features.delta_d_raw_m == pytest.approx(0.015, abs=0.004)


def test_imported_masks_without_truth_say_which_setting_to_change(tmp_path: Path) -> None:
    from anomap.change.extract import load_prepared
    from anomap.errors import InputError

    (tmp_path / "recording").mkdir()
    with pytest.raises(InputError, match=r"set segmenter\.source to 'geometric'"):
        load_prepared(tmp_path, ChangeConfig())
