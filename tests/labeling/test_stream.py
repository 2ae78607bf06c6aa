"""label_stream: a simulated thermal stream onto a map of the machine room (truth: instance
masks, the thermal images), and the stream's rules on a small hand-made recording (frames
outside the trajectory, keyframes, progress, units, colour, errors)."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from anomap.core.camera import PinholeCamera
from anomap.core.recording import Message, TopicInfo
from anomap.core.records import ImageRecord
from anomap.core.trajectory import Trajectory
from anomap.errors import CalibrationError, DataQualityWarning, DecodeError, InputError
from anomap.labeling.config import KeyframeConfig, LabelingConfig
from anomap.labeling.stream import label_stream
from anomap.labeling.values import image_values, thermal_celsius
from anomap.rig.resolution import RigResolution, SensorResolution

# -- end to end on the simulator ---------------------------------------------------------------


@pytest.fixture(scope="module")
def machine_room(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """1 s of the machine room (TA-Mapping's lab) seen by the A70 thermal camera at 1/4 size, and
    a map ray-cast from the route and two other places (1-2 cm spacing near the route)."""
    from anomap.io.recording import open_recording
    from anomap.io.trajectory import read_tum
    from anomap.rig.model import load_rig
    from anomap.rig.resolution import resolve_rig
    from anomap.sim.raycast import SceneRaycaster
    from anomap.sim.scenes import get_scene
    from anomap.sim.simulate import SimConfig, simulate

    out = tmp_path_factory.mktemp("labeling") / "mr"
    cfg = SimConfig(
        scene="machine_room", duration_s=1.0, scale=0.25, format="folder", sensors=("thermal_a70",)
    )
    sim = simulate(cfg, out)
    insp = sim.inspections[0]
    truth = read_tum(insp.truth / "trajectory.tum")
    rec = open_recording(insp.recording)
    resolution = resolve_rig(rec, load_rig(insp.rig))
    scene = get_scene("machine_room").build(seed=0)
    caster = SceneRaycaster(scene, nthreads=1)
    rng = np.random.default_rng(0)
    T0 = truth.T_ref_body[0]
    eyes = [
        T0[:3, 3] + [0.0, 0.0, 0.3],
        T0[:3, 3] + T0[:3, 0] * 1.5 + [0, 0, 0.5],
        T0[:3, 3] - T0[:3, 1] * 1.5 + [0, 0, 0.6],
    ]
    pts, ids = [], []
    for eye in eyes:
        d = rng.normal(size=(120_000, 3))
        hits = caster.cast(np.asarray(eye), d)
        ok = hits.hit & (hits.range_m < 8.0)
        pts.append(hits.point[ok] + rng.normal(scale=0.002, size=(int(ok.sum()), 3)))
        ids.append(hits.instance_id[ok])
    return {
        "recording": rec,
        "resolution": resolution,
        "trajectory": truth,
        "points": np.concatenate(pts),
        "ids": np.concatenate(ids),
        "masks": insp.truth / "masks" / "thermal",
    }


def _truth_masks(folder: Path):
    from anomap.sim.truth import read_mask

    def detect(image: ImageRecord) -> np.ndarray:
        return read_mask(folder / f"{image.stamp_ns}.png")

    return detect


def test_thermal_stream_onto_the_machine_room(machine_room: dict[str, Any]) -> None:
    m = machine_room
    cfg = LabelingConfig.model_validate(
        {"projection": {"hit_radius_m": 0.03}, "fusion": {"mask_fusion": "vote"}}
    )
    calls: list[tuple[int, int | None]] = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataQualityWarning)
        fused = label_stream(
            m["recording"],
            m["resolution"],
            m["trajectory"],
            m["points"],
            sensor="thermal",
            config=cfg,
            detector=_truth_masks(m["masks"]),
            progress=lambda d, t: calls.append((d, t)),
        )
    assert fused.frames_read == fused.frames_used == 5
    assert fused.frames_outside_trajectory == 0
    assert calls[-1] == (5, 5)
    assert fused.scalar is not None and fused.classes is not None
    seen = fused.classes.seen > 0
    assert seen.sum() > 20_000
    # the truth mask's instance at each labelled point is the point's own: occlusion-correct
    right = fused.classes.label[seen] == m["ids"][seen]
    assert right.mean() > 0.97
    # temperatures in °C from centikelvin: each object's points read what its pixels read
    t = fused.scalar.mean
    assert np.all(np.isfinite(t[seen])) and np.all(fused.scalar.count[seen] >= 1)
    assert 5.0 < np.nanmedian(t) < 60.0
    for inst in np.unique(m["ids"][seen]):
        on = seen & (m["ids"] == inst)
        if on.sum() > 500:
            spread = np.nanpercentile(t[on], 75) - np.nanpercentile(t[on], 25)
            assert spread < 3.0  # one object, one temperature (patches aside)
    fields = fused.point_fields()
    assert set(fields) == {
        "temperature_c_max",
        "temperature_c_mean",
        "temperature_c_count",
        "class_id",
        "class_probability",
        "class_views",
    }
    assert all(v.shape[0] == len(m["points"]) for v in fields.values())


# -- the stream's rules on a hand-made recording -----------------------------------------------

W, H = 40, 30
CAM = PinholeCamera.from_fov(W, H, hfov_deg=60.0, vfov_deg=47.0)
S = 1_000_000_000


class FakeRecording:
    """The Recording protocol over a list of images (what label_stream reads)."""

    def __init__(self, images: list[ImageRecord], topic: str = "/cam/image") -> None:
        self.images, self.topic = images, topic
        self.path = Path("fake")
        self.format = "folder"

    def topics(self) -> dict[str, TopicInfo]:
        return {self.topic: TopicInfo(self.topic, "sensor_msgs/msg/Image", len(self.images))}

    def messages(self, topics: Iterable[str] | None = None, **_: Any) -> Iterator[Message]:
        for im in self.images:
            yield Message(self.topic, "sensor_msgs/msg/Image", im.stamp_ns, im)


def _resolution(
    kind: str, camera: PinholeCamera | None = CAM, T: np.ndarray | None = None
) -> RigResolution:
    # camera optical frame looking along base x: z_cam = x_base, x_cam = -y_base, y_cam = -z_base
    T_base_cam = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1.0]])
    sensor = SensorResolution(
        name="cam",
        kind=kind,
        topic="/cam/image",
        msgtype="sensor_msgs/msg/Image",
        count=3,
        frame_id="cam",
        encoding=None,
        image_size=(W, H),
        camera=camera,
        camera_source="rig",
        T_base_sensor=T_base_cam if T is None else T,
        extrinsics_source="rig",
    )
    return RigResolution(base_frame="base_link", sensors=(sensor,))


def _wall() -> np.ndarray:
    """A wall 3 m ahead of the base (x = 3), 8 mm points."""
    g = np.arange(-1.5, 1.5, 0.008)
    yy, zz = np.meshgrid(g, g)
    return np.stack([np.full(yy.size, 3.0), yy.ravel(), zz.ravel()], axis=1)


def _still(span_s: list[float]) -> Trajectory:
    """A base standing still at the origin, poses every 0.1 s over [start, end] s."""
    st = np.arange(round(span_s[0] * S), round(span_s[1] * S) + 1, S // 10, dtype=np.int64)
    return Trajectory(st, np.tile(np.eye(4), (len(st), 1, 1)))


def _thermal(stamp_s: float, celsius: float) -> ImageRecord:
    ck = np.full((H, W), round((celsius + 273.15) * 100), dtype=np.uint16)
    return ImageRecord(round(stamp_s * S), "cam", "16UC1", ck)


def test_frames_outside_the_trajectory_are_counted_and_warned() -> None:
    rec = FakeRecording([_thermal(0.5, 20.0), _thermal(1.5, 30.0), _thermal(9.0, 80.0)])
    with pytest.warns(DataQualityWarning, match="1 of 3 images"):
        fused = label_stream(
            rec,
            _resolution("thermal"),
            _still([0.0, 2.0]),
            _wall(),
            sensor="cam",
        )
    assert (fused.frames_read, fused.frames_used, fused.frames_outside_trajectory) == (3, 2, 1)
    assert fused.scalar is not None
    seen = fused.scalar.seen
    assert seen.sum() > 1000
    np.testing.assert_allclose(fused.scalar.max[seen], 30.0, atol=0.01)
    np.testing.assert_allclose(fused.scalar.mean[seen], 25.0, atol=0.01)
    assert set(np.unique(fused.scalar.max_frame[seen])) == {1}
    np.testing.assert_array_equal(fused.frame_stamps_ns, [0.5 * S, 1.5 * S])


def _acoustic(stamp_s: float, db: float, shape: tuple[int, int] = (H, W)) -> ImageRecord:
    return ImageRecord(round(stamp_s * S), "cam", "32FC1", np.full(shape, db, np.float32))


def test_bad_frames_are_dropped_counted_and_warned_once() -> None:
    nan = _acoustic(0.4, 70.0)
    nan.pixels[3, 4] = np.nan
    inf = _acoustic(0.6, 70.0)
    inf.pixels[:] = np.inf
    small = _acoustic(0.8, 70.0, (H - 2, W - 2))
    frames = [_acoustic(0.2 * i, 40.0 + i) for i in range(1, 6)] + [nan, inf, small]
    rec = FakeRecording(sorted(frames, key=lambda im: im.stamp_ns))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fused = label_stream(
            rec, _resolution("acoustic"), _still([0.0, 2.0]), _wall(), sensor="cam", units="db"
        )
    quality = [w for w in caught if issubclass(w.category, DataQualityWarning)]
    assert len(quality) == 1 and "3 of 8 images of 'cam'" in str(quality[0].message)
    assert (fused.frames_read, fused.frames_used) == (8, 5)
    assert fused.dropped.to_json() == [
        {"topic": "/cam/image", "reason": "NaN/inf pixels", "frames": 2, "of": 8},
        {
            "topic": "/cam/image",
            "reason": f"{W - 2}x{H - 2} pixels, not the camera's {W}x{H}",
            "frames": 1,
            "of": 8,
        },
    ]
    # the dropped frames put nothing on the map: the loudest used frame is the last good one
    assert fused.scalar is not None
    seen = fused.scalar.seen
    np.testing.assert_allclose(fused.scalar.max[seen], 45.0)
    # an encoding its units do not arrive in is dropped too (16-bit is not dB)
    wrong = ImageRecord(S, "cam", "16UC1", np.full((H, W), 7, np.uint16))
    with pytest.warns(DataQualityWarning, match="1 of 3 images"):
        fused = label_stream(
            FakeRecording([_acoustic(0.5, 40.0), _acoustic(0.7, 41.0), wrong]),
            _resolution("acoustic"),
            _still([0.0, 2.0]),
            _wall(),
            sensor="cam",
            config=LabelingConfig(max_dropped_fraction=0.5),
        )
    assert fused.dropped.counts == {("/cam/image", "encoding 16UC1, not 32FC1 or 64FC1"): 1}


def test_a_stream_of_mostly_bad_frames_stops_with_the_commonest_reason() -> None:
    bad = [_acoustic(0.2 * i, 50.0) for i in range(1, 4)]
    for im in bad:
        im.pixels[0, 0] = np.nan
    rec = FakeRecording([_acoustic(0.1, 50.0), *bad])
    with pytest.raises(InputError, match=r"3 of 4 frames of /cam/image .*NaN/inf pixels, 3 frames"):
        label_stream(rec, _resolution("acoustic"), _still([0.0, 2.0]), _wall(), sensor="cam")
    # the share is a setting: with 1 no share of bad frames stops the run
    with pytest.warns(DataQualityWarning, match="3 of 4 images"):
        fused = label_stream(
            rec,
            _resolution("acoustic"),
            _still([0.0, 2.0]),
            _wall(),
            sensor="cam",
            config=LabelingConfig(max_dropped_fraction=1.0),
        )
    assert fused.frames_used == 1 and fused.dropped.dropped() == 3


def test_keyframes_skip_frames_until_the_camera_moves() -> None:
    rec = FakeRecording([_thermal(0.1 * i, 20.0 + i) for i in range(6)])
    moving = _still([0.0, 1.0])
    moving.T_ref_body[:, 1, 3] = moving.stamps_ns / S  # 1 m/s sideways: 0.1 m per frame
    cfg = LabelingConfig(keyframes=KeyframeConfig(enabled=True, min_translation_m=0.25))
    fused = label_stream(
        rec,
        _resolution("thermal"),
        moving,
        _wall(),
        sensor="cam",
        config=cfg,
    )
    # frames at 0, 0.3, (0.6 would be next): 0 m, 0.3 m, 0.6 m -> frames 0, 3 used
    assert fused.frames_used == 2 and fused.frames_skipped_keyframe == 4
    np.testing.assert_array_equal(fused.frame_stamps_ns, [0, round(0.3 * S)])


def test_rgb_stream_gives_colour() -> None:
    bgr = np.zeros((H, W, 3), np.uint8)
    bgr[..., 0] = 200  # blue in BGR
    rec = FakeRecording([ImageRecord(S // 2, "cam", "bgr8", bgr)])
    fused = label_stream(rec, _resolution("rgb"), _still([0.0, 1.0]), _wall(), sensor="cam")
    assert fused.color is not None and fused.scalar is None
    seen = fused.color.seen > 0
    assert seen.sum() > 1000
    assert (fused.color.rgb[seen] == [0, 0, 200]).all()
    assert set(fused.point_fields()) == {"rgb"}


def test_stream_errors_say_what_to_do() -> None:
    rec = FakeRecording([_thermal(0.5, 20.0)])
    traj = _still([0.0, 1.0])
    with pytest.raises(InputError, match="no sensor 'x'"):
        label_stream(rec, _resolution("thermal"), traj, _wall(), sensor="x")
    with pytest.raises(InputError, match="cameras"):
        label_stream(rec, _resolution("lidar"), traj, _wall(), sensor="cam")
    with pytest.raises(CalibrationError, match="intrinsics"):
        label_stream(rec, _resolution("thermal", camera=None), traj, _wall(), sensor="cam")
    other = Trajectory(traj.stamps_ns, traj.T_ref_body, child_frame="imu_link")
    with pytest.raises(CalibrationError, match="base"):
        label_stream(rec, _resolution("thermal"), other, _wall(), sensor="cam")
    big = PinholeCamera.from_fov(2 * W, 2 * H, hfov_deg=60.0, vfov_deg=47.0)
    # every frame of another size than the camera model: dropped, and the topic is unusable
    with pytest.raises(InputError, match=r"1 of 1 frames of /cam/image.*not the camera's 80x60"):
        label_stream(rec, _resolution("thermal", camera=big), traj, _wall(), sensor="cam")
    with pytest.raises(InputError, match="one id per pixel"):
        label_stream(
            rec,
            _resolution("thermal"),
            traj,
            _wall(),
            sensor="cam",
            detector=lambda im: np.zeros((3, 3), np.int32),
        )


def test_sparse_maps_are_warned_about() -> None:
    rec = FakeRecording([_thermal(0.5, 20.0)])
    sparse = _wall()[::7]
    with pytest.warns(DataQualityWarning, match="hit_radius_m"):
        label_stream(rec, _resolution("thermal"), _still([0.0, 1.0]), sparse, sensor="cam")


def test_thermal_units() -> None:
    ck = np.array([[29315, 0]], dtype=np.uint16)
    c = thermal_celsius(ck, units="centikelvin", encoding="16UC1")
    assert c[0, 0] == pytest.approx(20.0, abs=1e-4) and np.isnan(c[0, 1])
    k = np.array([[300.0, np.inf]], dtype=np.float32)
    c = thermal_celsius(k, units="kelvin", encoding="32FC1")
    assert c[0, 0] == pytest.approx(26.85, abs=1e-4) and np.isnan(c[0, 1])
    assert thermal_celsius(k[:, :1], units="celsius", encoding="32FC1")[0, 0] == 300.0
    with pytest.raises(InputError, match="Planck"):
        thermal_celsius(ck, units="radiometric", encoding="16UC1")
    with pytest.raises(DecodeError, match="kelvin or celsius"):
        thermal_celsius(k, units="centikelvin", encoding="32FC1")
    rec = ImageRecord(0, "cam", "32FC1", np.full((2, 2), 71.5, np.float32))
    assert image_values(rec, kind="acoustic")[0, 0] == 71.5
    with pytest.raises(InputError, match="depth"):
        image_values(rec, kind="depth")
