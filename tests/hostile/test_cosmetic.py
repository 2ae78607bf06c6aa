"""Family 11: what the user reads is right but badly said: a damaged recording said once per run
(not once per stage that reads it, not nested in itself), a worker process's warnings in the
CLI's one-line form (not Python's ``file.py:993: Category: ...`` block), and output folders with
the mode the umask gives (not a staging folder's private 0700)."""

from __future__ import annotations

import os
import shutil
import stat
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import pytest
from tests.hostile.harness import Case, cases_param, run_case

#: the sim's recording per format, as `anomap sim --format` writes it
_RECORDING = {"ros1": "recording.bag", "ros2-sqlite3": "recording"}


@pytest.fixture(scope="module")
def damage_sources(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A short machine-room inspection per bag format (intact; each case truncates a copy)."""
    from anomap.sim.simulate import SimConfig, simulate

    root = tmp_path_factory.mktemp("damage_sources")
    for fmt in _RECORDING:
        simulate(
            SimConfig(scene="machine_room", duration_s=2.0, scale=0.25, format=fmt),
            root / fmt,
        )
    return {fmt: root / fmt for fmt in _RECORDING}


def _truncated(source: Path, tmp: Path, fmt: str) -> dict[str, Path]:
    """A copy of ``source``'s recording whose storage file is cut at half its size."""
    bag = tmp / "in" / ("trunc50.bag" if fmt == "ros1" else "trunc50")
    if fmt == "ros1":
        bag.parent.mkdir()
        shutil.copy(source / _RECORDING[fmt], bag)
        storage = bag
    else:
        shutil.copytree(source / _RECORDING[fmt], bag)
        storage = next(bag.glob("*.db3"))
    os.truncate(storage, storage.stat().st_size // 2)
    shutil.copy(source / "rig.yaml", tmp / "rig.yaml")
    return {"bag": bag, "rig": tmp / "rig.yaml"}


def _assert_damage_said_once(err: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    # every line in the CLI's form: no raw Python warning (``rosbag.py:993: ...Warning:``)
    # and no source line Python prints below one
    assert all(line.startswith("anomap: warning: ") for line in lines), err
    damaged = [line for line in lines if "damaged" in line]
    assert len(damaged) == 1, err
    assert damaged[0].count("is damaged") == 1, damaged[0]  # not "is damaged (X is damaged (..."


DAMAGE_COMMANDS = {
    "info": ("info", "{bag}"),
    "info-json": ("info", "{bag}", "--json"),
    "info-rig": ("info", "{bag}", "--rig", "{rig}"),
    "inspect": ("inspect", "{bag}", "--rig", "{rig}", "--out", "{out}"),
}


@pytest.mark.parametrize("fmt", list(_RECORDING))
@pytest.mark.parametrize("command", list(DAMAGE_COMMANDS))
def test_a_truncated_bag_is_said_damaged_once(
    command: str,
    fmt: str,
    tmp_path: Path,
    hostile_places: dict[str, Path],
    damage_sources: dict[str, Path],
    capfd: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # inspect labels the acoustic camera in a worker process, also on a one-core machine; the
    # worker writes to the inherited stderr, which only capfd sees
    monkeypatch.setattr("anomap.core.background.free_cores", lambda: 2)

    def prepare(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        return _truncated(damage_sources[fmt], tmp, fmt)

    case = Case(f"{command}-{fmt}", DAMAGE_COMMANDS[command], code=0, prepare=prepare)
    _, _, err = run_case(case, tmp_path, hostile_places, capfd)
    _assert_damage_said_once(err)


def test_the_info_report_says_how_far_the_damaged_bag_was_read(
    tmp_path: Path,
    hostile_places: dict[str, Path],
    damage_sources: dict[str, Path],
    capsys: pytest.CaptureFixture[str],
) -> None:
    case = Case(
        "info-ros1-line",
        ("info", "{bag}"),
        code=0,
        prepare=lambda tmp, env: _truncated(damage_sources["ros1"], tmp, "ros1"),
    )
    _, out, err = run_case(case, tmp_path, hostile_places, capsys)
    (line,) = err.splitlines()
    assert line.startswith(f"anomap: warning: {tmp_path / 'in' / 'trunc50.bag'} is damaged (")
    assert "messages up to log time" in line and "rosbag reindex" in line
    assert "damaged" not in out  # the report leaves it to that one line


# --- output folders follow the umask ------------------------------------------------------------


@contextmanager
def _umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def _check_modes(out: Path, mask: int) -> None:
    folders = [out, *(p for p in out.rglob("*") if p.is_dir())]
    files = [p for p in out.rglob("*") if p.is_file()]
    assert len(folders) > 2 and files
    for p in folders:
        assert stat.S_IMODE(p.stat().st_mode) == 0o777 & ~mask, p
    for p in files:
        assert stat.S_IMODE(p.stat().st_mode) & ~(0o666 & ~mask) == 0, p


SIM = ("sim", "plenum", "--out", "{out}", "--duration", "1", "--scale", "0.25")

UMASK_CASES = [
    (Case("sim-folder-umask-022", (*SIM, "--format", "folder"), code=0), 0o022),
    (Case("sim-folder-umask-027", (*SIM, "--format", "folder"), code=0), 0o027),
    (Case("sim-ros1-umask-002", (*SIM, "--format", "ros1"), code=0), 0o002),
]


@cases_param([c for c, _ in UMASK_CASES])
def test_sim_output_folders_follow_the_umask(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    mask = {c.id: m for c, m in UMASK_CASES}[case.id]
    with _umask(mask):
        run_case(case, tmp_path, hostile_places, capsys)
    _check_modes(tmp_path / "out", mask)
