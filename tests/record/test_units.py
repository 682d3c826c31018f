"""The recording's parts without a run: sinks' addresses, the particle regions, a failing tap."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from kbs.record.sinks import RerunTarget, grpc_url, web_url
from kbs.record.world import containers_from_scene, regions


def test_addresses_of_a_viewer_and_of_the_web_viewer() -> None:
    assert grpc_url("9876") == "rerun+http://127.0.0.1:9876/proxy"
    assert grpc_url("host:1") == "rerun+http://host:1/proxy"
    assert grpc_url("rerun+http://h:2/proxy") == "rerun+http://h:2/proxy"
    url = web_url(9090, "rerun+http://127.0.0.1:9876/proxy")
    assert url == "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy"
    assert not RerunTarget() and RerunTarget(web=True)


CUP = {"kind": "cup", "height": 0.1, "wall": 0.005, "radius": 0.04, "sides": 8, "floor": 0.01}


def test_particles_are_coloured_by_the_region_the_sim_counts_them_in() -> None:
    scene = {"roles": {"source": "cup", "destination": "bowl"}}
    scene["containers"] = {"cup": dict(CUP, body="cup"), "bowl": dict(CUP, body="bowl")}
    up = {"quat": [1.0, 0.0, 0.0, 0.0]}
    objects = {"cup": {"pos": [0.0, 0.0, 1.0], **up}, "bowl": {"pos": [0.5, 0.0, 0.6], **up}}
    points = [[0, 0, 1.05], [0.25, 0, 0.9], [0.5, 0, 0.65], [0.9, 0, 0.6]]
    st = SimpleNamespace(
        scene=scene, objects=objects, particles={"particles": np.array(points, dtype=np.float32)}
    )
    got = regions(st, containers_from_scene(scene), 0.005)
    assert got.tolist() == [0, 1, 2, 3]  # source, in flight, destination, spilled


def test_a_failing_recording_stops_itself_not_the_run(tmp_path) -> None:
    pytest.importorskip("rerun")
    import rerun as rr

    from kbs.record.recorder import Recorder

    rec = rr.RecordingStream("kbs-test", make_default=False)
    rec.save(str(tmp_path / "t.rrd"))
    recorder = Recorder(RerunTarget(save=None), "pr2", "t", rec=rec)
    recorder.take("state", object())  # not a state: the recorder fails inside
    assert recorder.failed and "stopped early" in recorder.summary()
    recorder.take("state", object())  # and takes nothing more, quietly
    recorder.close()


def test_a_window_of_sim_time_is_start_colon_end_in_seconds() -> None:
    from kbs.record.cut import CutError, parse_window

    assert parse_window("50:56") == (50.0, 56.0)
    assert parse_window(":2.5") == (0.0, 2.5)
    assert parse_window("10:") == (10.0, float("inf"))
    for bad in ("50", "a:b", "5:5", "6:5", "-1:2", "nan:3"):
        with pytest.raises(CutError):
            parse_window(bad)
