"""The processed-URDF cache: a valid file is reused as it is, a changed input gives a new file,
damaged files are rebuilt and writes are atomic."""

from __future__ import annotations

import shutil
import threading
from pathlib import Path

import pytest

import robots.registry
import robots.urdf
from robots import cache, robot_spec


@pytest.fixture()
def builds(monkeypatch) -> list[str]:
    """Counts the runs of the URDF processor (one entry per processed source)."""
    calls: list[str] = []
    real = robots.registry.process_urdf

    def counting(src, source_text, erd):
        calls.append(src.relpath)
        return real(src, source_text, erd)

    monkeypatch.setattr(robots.registry, "process_urdf", counting)
    return calls


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_cache_is_rebuilt_when_missing(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("KBS_CACHE", str(tmp_path))
    first = robot_spec("pr2").urdf_path
    assert first.parent == tmp_path / "robots"
    text = first.read_text()
    first.unlink()
    again = robot_spec("pr2").urdf_path
    assert again == first and again.read_text() == text
    assert "package://" not in text


def test_a_valid_file_is_reused_without_processing_or_rewriting(
    tmp_path, monkeypatch, builds
) -> None:
    monkeypatch.setenv("KBS_CACHE", str(tmp_path))
    first = robot_spec("pr2")
    assert builds == ["pr2_description/urdf/pr2.urdf"]
    before = first.urdf_path.stat()
    again = robot_spec("pr2")
    after = again.urdf_path.stat()
    assert builds == ["pr2_description/urdf/pr2.urdf"]  # not processed a second time
    assert (after.st_ino, after.st_mtime_ns, after.st_size) == (
        before.st_ino,
        before.st_mtime_ns,
        before.st_size,
    )
    assert again == first  # the spec read back from the file is the processed one
    assert _leftovers(first.urdf_path.parent) == []


def test_a_new_processor_version_gives_a_new_file(tmp_path, monkeypatch, builds) -> None:
    monkeypatch.setenv("KBS_CACHE", str(tmp_path))
    old = robot_spec("pr2").urdf_path
    stamp = old.stat().st_mtime_ns
    monkeypatch.setattr(robots.urdf, "PROCESSOR_VERSION", robots.urdf.PROCESSOR_VERSION + 1)
    new = robot_spec("pr2").urdf_path
    assert new != old and new.is_file() and len(builds) == 2
    assert old.stat().st_mtime_ns == stamp  # the other version's file is left alone


def test_a_changed_source_gives_a_new_file(tmp_path, monkeypatch, builds) -> None:
    monkeypatch.setenv("KBS_CACHE", str(tmp_path / "cache"))
    erd = tmp_path / "erd"
    relpath = robots.registry.SOURCES["pr2"].relpath
    (erd / relpath).parent.mkdir(parents=True)
    shutil.copy(robots.registry.robots_dir() / relpath, erd / relpath)
    monkeypatch.setattr(robots.registry, "robots_dir", lambda: erd)
    old = robot_spec("pr2").urdf_path
    assert robot_spec("pr2").urdf_path == old and len(builds) == 1
    with (erd / relpath).open("a") as fh:
        fh.write("<!-- a new release -->\n")
    new = robot_spec("pr2").urdf_path
    assert new != old and len(builds) == 2
    assert new.read_text() == old.read_text()  # a comment changes the key, not the processing


def test_a_damaged_file_is_rebuilt(tmp_path, monkeypatch, builds) -> None:
    monkeypatch.setenv("KBS_CACHE", str(tmp_path))
    path = robot_spec("pr2").urdf_path
    text = path.read_text()
    path.write_text(text[: len(text) // 2])  # as if a writer had been killed half-way
    assert robot_spec("pr2").urdf_path == path and len(builds) == 2
    assert path.read_text() == text


def test_a_failed_write_leaves_the_old_file_and_no_temp_file(tmp_path, monkeypatch) -> None:
    target = tmp_path / "robot.urdf"
    target.write_text("old")

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(cache.os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        cache.write_atomic(target, "new")
    assert target.read_text() == "old" and _leftovers(tmp_path) == []


def test_an_unwritable_cache_falls_back_to_the_temp_directory(tmp_path, monkeypatch) -> None:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    monkeypatch.setenv("KBS_CACHE", str(blocker))  # $KBS_CACHE/robots cannot be created
    monkeypatch.setattr(cache, "fallback_dir", lambda: tmp_path / "tmp")
    spec = robot_spec("pr2")
    assert spec.urdf_path.parent == tmp_path / "tmp" and spec.urdf_path.is_file()


def test_concurrent_first_calls_agree(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("KBS_CACHE", str(tmp_path))
    results: list[object] = []
    start = threading.Barrier(4)

    def call() -> None:
        start.wait()
        results.append(robot_spec("tiago"))

    threads = [threading.Thread(target=call) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 4 and all(r == results[0] for r in results)
    assert _leftovers(tmp_path / "robots") == []


def test_the_key_separates_its_parts() -> None:
    assert cache.cache_key("ab", "c") != cache.cache_key("a", "bc")
    assert cache.cache_key("a", "b") == cache.cache_key("a", "b")
