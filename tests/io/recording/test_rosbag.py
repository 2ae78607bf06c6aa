"""Reading ROS 1 / ROS 2 (sqlite3, mcap) bags: topics, stamp scans, decoded messages, damage."""

from __future__ import annotations

import hashlib
import os
import shutil
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from anomap.core.recording import Recording
from anomap.core.records import ImageRecord, ScalarRecord, ScanRecord, TransformsRecord
from anomap.errors import (
    DamagedRecordingWarning,
    DataQualityWarning,
    DecodeError,
    FormatError,
    InputError,
    RecordingError,
)
from anomap.io.recording import rosbag as rosbag_module
from anomap.io.recording.rosbag import RosbagRecording

if TYPE_CHECKING:
    from conftest import BagFormat, Item, MsgFactory

LOG_DELAY_NS = 100_000_000
SAMPLE_TOPICS = {
    "/camera/image": ("sensor_msgs/msg/Image", 5),
    "/camera/info": ("sensor_msgs/msg/CameraInfo", 5),
    "/lidar/points": ("sensor_msgs/msg/PointCloud2", 5),
    "/imu": ("sensor_msgs/msg/Imu", 5),
    "/env/temperature": ("sensor_msgs/msg/Temperature", 5),
    "/env/humidity": ("sensor_msgs/msg/RelativeHumidity", 5),
    "/odom": ("nav_msgs/msg/Odometry", 5),
    "/pose": ("geometry_msgs/msg/PoseStamped", 5),
    "/tf": ("tf2_msgs/msg/TFMessage", 5),
    "/chatter": ("std_msgs/msg/String", 5),
    "/tf_static": ("tf2_msgs/msg/TFMessage", 1),
}
SampleBag = tuple["BagFormat", Path, list["Item"]]


def _storage(bag: Path) -> Path:
    return (
        bag
        if bag.is_file()
        else next(p for p in sorted(bag.iterdir()) if p.suffix in (".db3", ".mcap"))
    )


def _copy(src: Path, dst: Path) -> Path:
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy2(src, dst)
    return dst


def _fingerprint(path: Path) -> dict[str, tuple[str, int]]:
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    return {
        p.name: (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns) for p in files
    }


def _read_all(rec: RosbagRecording) -> tuple[int, int]:
    return sum(1 for _ in rec.scan_stamps()), sum(1 for _ in rec.messages())


# ---- opening --------------------------------------------------------------------------------


def test_implements_recording_protocol(sample_bag: SampleBag) -> None:
    fmt, path, _ = sample_bag
    with RosbagRecording(path) as rec:
        assert isinstance(rec, Recording)
        assert rec.format == fmt
        assert rec.path == path
        assert rec.damage is None


def test_missing_path(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="does not exist"):
        RosbagRecording(tmp_path / "nope.bag")


def test_not_a_bag(tmp_path: Path) -> None:
    path = tmp_path / "notes.bag"
    path.write_text("not a bag at all\n")
    with pytest.raises(FormatError, match=r"ROS 1 \.bag"):
        RosbagRecording(path)


def test_folder_without_any_bag(tmp_path: Path) -> None:
    (tmp_path / "readme.txt").write_text("x")
    with pytest.raises(FormatError, match=r"metadata\.yaml"):
        RosbagRecording(tmp_path)


def test_metadata_lists_a_missing_storage_file(
    tmp_path: Path, bag_writer: Callable[..., Path]
) -> None:
    bag = _copy(bag_writer("ros2-sqlite3", lambda f: f.sample_items(1)), tmp_path / "bag")
    meta = bag / "metadata.yaml"
    meta.write_text(meta.read_text().replace("sample_sqlite3.db3", "gone.db3"))
    with pytest.raises(RecordingError, match=r"missing: gone\.db3"):
        RosbagRecording(bag)


def test_unreadable_metadata_says_what_to_do(
    tmp_path: Path, bag_writer: Callable[..., Path]
) -> None:
    bag = _copy(bag_writer("ros2-mcap", lambda f: f.sample_items(1)), tmp_path / "bag")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    with pytest.raises(RecordingError, match="delete or move it away"):
        RosbagRecording(bag)


def test_unknown_ros2_distro(sample_bag: SampleBag) -> None:
    with pytest.raises(InputError, match=r"unknown ROS 2 distribution 'rolling2'.*humble"):
        RosbagRecording(sample_bag[1], ros2_distro="rolling2")


@pytest.mark.parametrize("fmt", ["ros2-sqlite3", "ros2-mcap"])
def test_file_compressed_ros2_bag(bag_writer: Callable[..., Path], fmt: BagFormat) -> None:
    bag = bag_writer(fmt, lambda f: f.sample_items(2), compression="zstd-file")
    assert any(p.name.endswith(".zstd") for p in bag.iterdir())
    with RosbagRecording(bag) as rec:
        assert rec.format == fmt
        assert _read_all(rec) == (21, 19)
        assert rec.damage is None


def test_close_is_idempotent(sample_bag: SampleBag) -> None:
    rec = RosbagRecording(sample_bag[1])
    rec.close()
    rec.close()


# ---- topics ---------------------------------------------------------------------------------


def test_topics_types_and_counts(sample_bag: SampleBag) -> None:
    _, path, _ = sample_bag
    with RosbagRecording(path) as rec:
        topics = rec.topics()
    assert {k: (v.msgtype, v.count) for k, v in topics.items()} == SAMPLE_TOPICS
    assert all(v.name == k for k, v in topics.items())


def test_topics_read_no_messages(sample_bag: SampleBag, monkeypatch: pytest.MonkeyPatch) -> None:
    with RosbagRecording(sample_bag[1]) as rec:

        def boom(*_: Any) -> None:
            raise AssertionError("topics() read messages")

        monkeypatch.setattr(rec._source, "raw", boom)
        assert len(rec.topics()) == len(SAMPLE_TOPICS)


def test_ros1_topics_have_log_time_ranges(bag_writer: Callable[..., Path]) -> None:
    items: list[Any] = []
    path = bag_writer("ros1", lambda f: items.extend(f.sample_items()) or items)
    with RosbagRecording(path) as rec:
        info = rec.topics()["/imu"]
    logs = [it.log_ns for it in items if it.topic == "/imu"]
    assert (info.log_start_ns, info.log_end_ns) == (min(logs), max(logs))


# ---- stamp scan -----------------------------------------------------------------------------


def test_scan_stamps_are_header_time_not_log_time(sample_bag: SampleBag) -> None:
    _, path, items = sample_bag
    with RosbagRecording(path) as rec:
        entries = list(rec.scan_stamps())
    assert len(entries) == len(items)
    by_key = {(it.topic, it.log_ns): it for it in items}
    for e in entries:
        assert (e.topic, e.log_ns) in by_key
        if e.topic == "/chatter":
            assert (e.stamp_ns, e.has_header) == (e.log_ns, False)
        else:
            assert e.has_header, e.topic
            assert e.stamp_ns == e.log_ns - LOG_DELAY_NS, e.topic
        assert e.size_bytes > 0
    logs = [e.log_ns for e in entries]
    assert logs == sorted(logs)


def test_scan_stamps_topic_filter(sample_bag: SampleBag) -> None:
    with RosbagRecording(sample_bag[1]) as rec:
        entries = list(rec.scan_stamps(["/imu", "/tf"]))
        assert {e.topic for e in entries} == {"/imu", "/tf"}
        assert len(entries) == 10
        assert [e.topic for e in rec.scan_stamps("/imu")] == ["/imu"] * 5


def test_scan_stamps_size_is_serialised_size(
    sample_bag: SampleBag, ros1_factory: MsgFactory, ros2_factory: MsgFactory
) -> None:
    fmt, path, items = sample_bag
    factory = ros1_factory if fmt == "ros1" else ros2_factory
    expected = {(it.topic, it.log_ns): len(factory.serialize(it.msg, it.msgtype)) for it in items}
    with RosbagRecording(path) as rec:
        for e in rec.scan_stamps():
            assert e.size_bytes == expected[(e.topic, e.log_ns)]


def test_unknown_topic(sample_bag: SampleBag) -> None:
    with (
        RosbagRecording(sample_bag[1]) as rec,
        pytest.raises(RecordingError, match="no topic /nope"),
    ):
        rec.scan_stamps(["/nope"])


def test_big_endian_cdr_header_stamps(
    bag_writer: Callable[..., Path], ros2_factory: MsgFactory
) -> None:
    f = ros2_factory

    def items(_: MsgFactory) -> list[Any]:
        out = []
        for it in f.sample_items(2):
            if it.topic in ("/imu", "/tf", "/camera/image"):
                raw = f.serialize(it.msg, it.msgtype, little_endian=False)
                out.append(f.Item(it.topic, it.msgtype, it.log_ns, raw))
        return out

    bag = bag_writer("ros2-mcap", items)
    with RosbagRecording(bag) as rec:
        entries = list(rec.scan_stamps())
        assert len(entries) == 6
        assert all(e.has_header and e.stamp_ns == e.log_ns - LOG_DELAY_NS for e in entries)
        assert all(m.stamp_ns == m.log_ns - LOG_DELAY_NS for m in rec.messages())


def test_empty_tf_message_uses_log_time(bag_writer: Callable[..., Path]) -> None:
    def items(f: MsgFactory) -> list[Any]:
        return [f.Item("/tf", "tf2_msgs/msg/TFMessage", 1234, f.tf_message([]))]

    for fmt in ("ros1", "ros2-sqlite3"):
        with RosbagRecording(bag_writer(fmt, items)) as rec:
            (entry,) = rec.scan_stamps()
            assert (entry.stamp_ns, entry.has_header) == (1234, False)
            (msg,) = rec.messages()
            assert msg.stamp_ns == 1234


# ---- messages -------------------------------------------------------------------------------


def test_messages_decode_every_supported_topic(sample_bag: SampleBag) -> None:
    _, path, items = sample_bag
    with RosbagRecording(path) as rec:
        messages = list(rec.messages())
    assert len(messages) == len([it for it in items if it.topic != "/chatter"])
    assert all(m.stamp_ns == m.log_ns - LOG_DELAY_NS for m in messages)
    by_topic = {m.topic: m for m in messages}
    assert "/chatter" not in by_topic
    assert isinstance(by_topic["/camera/image"].record, ImageRecord)
    assert isinstance(by_topic["/lidar/points"].record, ScanRecord)
    assert len(by_topic["/lidar/points"].record.cloud) == 20
    temp = by_topic["/env/temperature"].record
    assert isinstance(temp, ScalarRecord)
    assert temp.quantity == "temperature_c"
    static = by_topic["/tf_static"].record
    assert isinstance(static, TransformsRecord)
    assert static.transforms[0].static
    tf = by_topic["/tf"].record
    assert isinstance(tf, TransformsRecord)
    assert not tf.transforms[0].static
    assert by_topic["/imu"].msgtype == "sensor_msgs/msg/Imu"


def test_messages_match_what_was_written(sample_bag: SampleBag) -> None:
    _, path, items = sample_bag
    images = [it.msg for it in items if it.topic == "/camera/image"]
    with RosbagRecording(path) as rec:
        got = [m.record for m in rec.messages(["/camera/image"])]
    assert len(got) == len(images)
    for rec_, msg in zip(got, images, strict=True):
        assert isinstance(rec_, ImageRecord)
        np.testing.assert_array_equal(rec_.pixels.ravel(), msg.data)


def test_messages_of_an_undecodable_topic_raise_before_reading(sample_bag: SampleBag) -> None:
    with (
        RosbagRecording(sample_bag[1]) as rec,
        pytest.raises(DecodeError, match=r"/chatter \(std_msgs/msg/String\)"),
    ):
        rec.messages(["/chatter"])


def _bad_image_bag(bag_writer: Callable[..., Path], fmt: BagFormat) -> Path:
    def items(f: MsgFactory) -> list[Any]:
        good = [it for it in f.sample_items(3) if it.topic in ("/imu", "/camera/image")]
        bad = f.image(
            good[0].log_ns, np.zeros(4, np.uint8), height=2, width=2, encoding="yuv9", step=2
        )
        good.insert(1, f.Item("/camera/image", "sensor_msgs/msg/Image", good[0].log_ns + 7, bad))
        return good

    return bag_writer(fmt, items)


def test_decode_failure_names_topic_and_log_time(bag_writer: Callable[..., Path]) -> None:
    bag = _bad_image_bag(bag_writer, "ros2-sqlite3")
    with RosbagRecording(bag) as rec:
        it = rec.messages()
        with pytest.raises(DecodeError, match=r"on /camera/image logged at \d+ ns.*'yuv9'"):
            list(it)


def test_decode_failure_skip_warns_once_per_topic(bag_writer: Callable[..., Path]) -> None:
    bag = _bad_image_bag(bag_writer, "ros1")
    with (
        RosbagRecording(bag) as rec,
        pytest.warns(DataQualityWarning, match="1 message.*/camera/image"),
    ):
        messages = list(rec.messages(on_error="skip"))
    assert len(messages) == 6


def test_ros2_bag_without_definitions_uses_default_typestore(
    bag_writer: Callable[..., Path],
) -> None:
    for fmt in ("ros2-sqlite3", "ros2-mcap"):
        bag = bag_writer(fmt, lambda f: f.sample_items(2), with_msgdefs=False)
        with RosbagRecording(bag) as rec:
            entries = list(rec.scan_stamps())
            assert sum(e.has_header for e in entries) == 19  # all but the two /chatter
            assert len(list(rec.messages())) == 19


def test_compressed_bags(bag_writer: Callable[..., Path]) -> None:
    for fmt, comp in [
        ("ros1", "bz2"),
        ("ros1", "lz4"),
        ("ros2-sqlite3", "zstd"),
        ("ros2-mcap", "zstd"),
    ]:
        bag = bag_writer(fmt, lambda f: f.sample_items(2), compression=comp)
        with RosbagRecording(bag) as rec:
            assert _read_all(rec) == (21, 19), (fmt, comp)
            assert rec.damage is None


def test_stopping_early_then_reading_again(sample_bag: SampleBag) -> None:
    with RosbagRecording(sample_bag[1]) as rec:
        for _ in rec.messages():
            break
        assert len(list(rec.messages(["/imu"]))) == 5


def test_progress_is_reported_and_ends_at_total(
    sample_bag: SampleBag, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[tuple[int, int | None]] = []
    with RosbagRecording(sample_bag[1]) as rec:
        list(rec.scan_stamps(progress=lambda d, t: calls.append((d, t))))
        assert 1 <= len(calls) <= 3  # throttled to 10 Hz: a tiny bag gets the first and last
        assert calls[-1] == (51, 51)
        monkeypatch.setattr(rosbag_module, "PROGRESS_INTERVAL_S", 0.0)
        calls.clear()
        list(rec.messages(["/imu"], progress=lambda d, t: calls.append((d, t))))
        assert [d for d, _ in calls] == [1, 2, 3, 4, 5, 5]


# ---- layouts without metadata, renamed files ------------------------------------------------


@pytest.mark.parametrize("fmt", ["ros2-sqlite3", "ros2-mcap"])
def test_folder_whose_metadata_is_lost(
    tmp_path: Path, bag_writer: Callable[..., Path], fmt: BagFormat
) -> None:
    bag = _copy(bag_writer(fmt, lambda f: f.sample_items()), tmp_path / "bag")
    (bag / "metadata.yaml").unlink()
    with RosbagRecording(bag) as rec:
        assert rec.format == fmt
        assert {k: (v.msgtype, v.count) for k, v in rec.topics().items()} == SAMPLE_TOPICS
        assert _read_all(rec) == (51, 46)
        assert rec.damage is None


@pytest.mark.parametrize("fmt", ["ros2-sqlite3", "ros2-mcap"])
def test_split_bag_whose_metadata_is_lost(
    tmp_path: Path, bag_writer: Callable[..., Path], fmt: BagFormat
) -> None:
    items: list[Any] = []
    first = bag_writer(fmt, lambda f: items.extend(f.sample_items(4)) or items[:22])
    second = bag_writer(fmt, lambda f: items[22:])
    split = tmp_path / "split"
    split.mkdir()
    suffix = _storage(first).suffix
    for i, part in enumerate((second, first)[::-1]):  # natural order: split_0, split_1, ...
        shutil.copy(_storage(part), split / f"split_{i}{suffix}")
    with RosbagRecording(split) as rec:
        assert sum(t.count for t in rec.topics().values()) == len(items)
        entries = list(rec.scan_stamps())
    assert [(e.topic, e.log_ns) for e in entries] == [(it.topic, it.log_ns) for it in items]


def test_bare_and_renamed_storage_file(tmp_path: Path, sample_bag: SampleBag) -> None:
    fmt, path, _ = sample_bag
    for name in ("bare" + _storage(path).suffix, "renamed.data"):
        copy = shutil.copy(_storage(path), tmp_path / name)
        with RosbagRecording(copy) as rec:
            assert rec.format == fmt
            assert len(rec.topics()) == len(SAMPLE_TOPICS)
            assert _read_all(rec) == (51, 46)


# ---- never modifying the input --------------------------------------------------------------


def test_reading_does_not_modify_the_input(tmp_path: Path, sample_bag: SampleBag) -> None:
    _, path, _ = sample_bag
    intact = _copy(path, tmp_path / path.name)
    damaged = _copy(path, tmp_path / ("cut_" + path.name))
    os.truncate(_storage(damaged), int(_storage(damaged).stat().st_size * 0.6))
    for bag in (intact, damaged):
        before = _fingerprint(bag)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DamagedRecordingWarning)
            with RosbagRecording(bag) as rec:
                rec.topics()
                _read_all(rec)
        assert _fingerprint(bag) == before, bag.name


# ---- damaged recordings ---------------------------------------------------------------------

DAMAGE_CASES = [
    ("ros1", "none"),
    ("ros1", "bz2"),
    ("ros1", "lz4"),
    ("ros2-sqlite3", "none"),
    ("ros2-sqlite3", "zstd"),
    ("ros2-mcap", "none"),
    ("ros2-mcap", "zstd"),
]


@pytest.fixture(scope="module")
def damage_source(
    bag_writer: Callable[..., Path],
) -> Callable[[BagFormat, str], tuple[Path, list[Any]]]:
    """An intact multi-chunk bag per (format, compression) and its stamp entries."""
    cache: dict[tuple[str, str], tuple[Path, list[Any]]] = {}

    def get(fmt: BagFormat, compression: str) -> tuple[Path, list[Any]]:
        key = (fmt, compression)
        if key not in cache:
            bag = bag_writer(
                fmt,
                lambda f: f.sample_items(30, image_size=(100, 100)),
                compression=compression,
                chunk_threshold=20_000,
            )
            with RosbagRecording(bag) as rec:
                cache[key] = (bag, list(rec.scan_stamps()))
        return cache[key]

    return get


@pytest.mark.parametrize(("fmt", "compression"), DAMAGE_CASES)
def test_truncated_bag_reads_a_prefix_then_records_damage(
    tmp_path: Path,
    damage_source: Callable[..., tuple[Path, list[Any]]],
    fmt: BagFormat,
    compression: str,
) -> None:
    source, intact = damage_source(fmt, compression)
    bag = _copy(source, tmp_path / source.name)
    os.truncate(_storage(bag), int(_storage(bag).stat().st_size * 0.6))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with RosbagRecording(bag) as rec:
            entries = list(rec.scan_stamps())
            damage = rec.damage
            messages = list(rec.messages())
    damaged = [w for w in caught if issubclass(w.category, DamagedRecordingWarning)]
    assert len(damaged) == 1, [str(w.message) for w in caught]
    assert damage is not None
    assert 0 < len(entries) < len(intact)
    assert entries == intact[: len(entries)]
    assert damage.messages_read == len(entries)
    assert damage.last_good_stamp_ns == entries[-1].log_ns
    assert str(damage.last_good_stamp_ns) in str(damaged[0].message)
    assert "truncated" in damage.reason or "malformed" in damage.reason
    assert len(messages) == sum(e.topic != "/chatter" for e in entries)


@pytest.mark.parametrize("fmt", ["ros1", "ros2-mcap", "ros2-sqlite3"])
def test_bag_corrupted_in_the_middle(
    tmp_path: Path, damage_source: Callable[..., tuple[Path, list[Any]]], fmt: BagFormat
) -> None:
    source, intact = damage_source(fmt, "none")
    bag = _copy(source, tmp_path / source.name)
    storage = _storage(bag)
    size = storage.stat().st_size
    with storage.open("r+b") as f:  # the copy, not the fixture's bag
        f.seek(size // 2)
        f.write(np.random.default_rng(1).bytes(20_000))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with RosbagRecording(bag) as rec:
            n_stamps, _ = _read_all(rec)
            damage = rec.damage
    assert sum(issubclass(w.category, DamagedRecordingWarning) for w in caught) == 1
    assert damage is not None
    assert 0 < n_stamps < len(intact)


def test_ros1_bag_of_a_killed_recorder_has_no_index(
    tmp_path: Path, ros1_factory: MsgFactory
) -> None:
    from rosbags.rosbag1 import Writer

    f = ros1_factory
    items = f.sample_items(30, image_size=(100, 100))
    writer = Writer(tmp_path / "killed.bag")
    writer.chunk_threshold = 20_000
    writer.open()
    conns: dict[str, Any] = {}
    for it in items:
        if it.topic not in conns:
            conns[it.topic] = writer.add_connection(it.topic, it.msgtype, typestore=f.ts)
        writer.write(conns[it.topic], it.log_ns, f.serialize(it.msg, it.msgtype))
    writer.abort()  # chunks written so far stay, the index is never written
    with (
        pytest.warns(DamagedRecordingWarning, match="no index"),
        RosbagRecording(tmp_path / "killed.bag") as rec,
    ):
        topics = rec.topics()  # no index: counted by one scan
        entries = list(rec.scan_stamps())
        assert rec.damage is not None
        assert rec.damage.messages_read == len(entries)
    assert 0 < len(entries) < len(items)
    assert sum(t.count for t in topics.values()) == len(entries)
    assert all(e.stamp_ns == e.log_ns - LOG_DELAY_NS for e in entries if e.topic != "/chatter")
    imu = topics["/imu"]
    assert imu.msgtype == "sensor_msgs/msg/Imu"
    assert 0 < imu.log_start_ns < imu.log_end_ns


def test_damaged_ros2_folder_topics_come_from_metadata(
    tmp_path: Path, damage_source: Callable[..., tuple[Path, list[Any]]]
) -> None:
    source, intact = damage_source("ros2-mcap", "none")
    bag = _copy(source, tmp_path / source.name)
    os.truncate(_storage(bag), int(_storage(bag).stat().st_size * 0.5))
    with RosbagRecording(bag) as rec:
        topics = rec.topics()  # instant: the metadata still lists what was recorded
        assert rec.damage is None
        assert sum(t.count for t in topics.values()) == len(intact)
        with pytest.warns(DamagedRecordingWarning):
            assert len(list(rec.scan_stamps())) < len(intact)


def test_damage_is_warned_once_per_recording(
    tmp_path: Path, damage_source: Callable[..., tuple[Path, list[Any]]]
) -> None:
    source, _ = damage_source("ros1", "none")
    bag = shutil.copy(source, tmp_path / "cut.bag")
    os.truncate(bag, int(Path(bag).stat().st_size * 0.5))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with RosbagRecording(bag) as rec:
            list(rec.scan_stamps())
            list(rec.scan_stamps(["/imu"]))
            list(rec.messages())
    assert sum(issubclass(w.category, DamagedRecordingWarning) for w in caught) == 1


def test_file_truncated_inside_the_bag_header(
    tmp_path: Path, bag_writer: Callable[..., Path]
) -> None:
    bag = shutil.copy(bag_writer("ros1", lambda f: f.sample_items(1)), tmp_path / "stub.bag")
    os.truncate(bag, 30)
    with pytest.warns(DamagedRecordingWarning, match="cut off"), RosbagRecording(bag) as rec:
        assert list(rec.scan_stamps()) == []
        assert rec.damage is not None
        assert rec.damage.messages_read == 0


# ---- streaming ------------------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["ros1", "ros2-sqlite3", "ros2-mcap"])
def test_memory_stays_flat_on_a_50_mb_bag(bag_writer: Callable[..., Path], fmt: BagFormat) -> None:
    def items(f: MsgFactory) -> Any:
        pixels = np.zeros((1000, 1000), np.uint8)
        for i in range(50):
            pixels[:] = i
            stamp = 1_700_000_000_000_000_000 + i * 10**8
            msg = f.image_from_pixels(stamp, pixels, "mono8")
            yield f.Item(
                "/camera/image",
                "sensor_msgs/msg/Image",
                stamp + LOG_DELAY_NS,
                f.serialize(msg, msg.__msgtype__),
            )

    bag = bag_writer(fmt, items)
    with RosbagRecording(bag) as rec:
        tracemalloc.start()
        try:
            n_stamps = sum(1 for _ in rec.scan_stamps())
            _, peak_scan = tracemalloc.get_traced_memory()
            tracemalloc.reset_peak()
            total = 0
            for m in rec.messages():
                assert isinstance(m.record, ImageRecord)
                total += int(m.record.pixels[0, 0])
            _, peak_messages = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert n_stamps == 50
    assert total == sum(range(50))
    assert peak_scan < 20 * 2**20, peak_scan
    assert peak_messages < 20 * 2**20, peak_messages
