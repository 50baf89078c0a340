import math
import socket
import time
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rrc

from devlearn.perception.vision import Detection
from devlearn.recording.rerun_sink import RerunSink, RerunSinkError
from robot_hal import StereoFrame

URDF = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="base"><visual><geometry><box size="0.2 0.2 0.05"/></geometry></visual></link>
  <link name="head"><visual><geometry><box size="0.05 0.1 0.05"/></geometry></visual></link>
  <joint name="head_pan" type="revolute">
    <parent link="base"/><child link="head"/><origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1.2" upper="1.2" effort="1" velocity="3"/>
  </joint>
</robot>
"""


def _column(chunks, entity, component):
    values = []
    for c in chunks:
        batch = c.to_record_batch()
        if c.entity_path == entity and component in batch.schema.names:
            values += batch.column(component).to_pylist()
    return values


def test_recording_round_trip(tmp_path):
    urdf = tmp_path / "tiny.urdf"
    urdf.write_text(URDF)
    rrd = tmp_path / "run" / "recording.rrd"
    sink = RerunSink("save", path=rrd, joint_map={"pan": "head_pan"})
    sink.log_robot_model(urdf)
    for k in range(3):
        sink.set_time(0.1 * k, k)
        img = np.full((15, 20, 3), 40 * k, np.uint8)
        det = Detection(3.0, 4.0, 1.5, 7.0, (20, 15))
        frame = StereoFrame(img, img, 0.1 * k, 0.1 * k, {"pan": 0.0, "tilt": 0.0})
        sink.log_stereo(frame, ([det], None))
        sink.log_track(frame, [(3.2, 4.1), (2.2, 4.1)], 0.4)
        sink.log_scalar("train/R1/mae", 0.5 / (k + 1))
        sink.log_event(f"stage shoulder_elbow epoch {k}")
        sink.log_joints("head", {"pan": 0.1 * k, "tilt": -0.6})
        sink.log_robot_pose({"pan": 0.1 * k, "gripper": 1.0})
        sink.log_grasp({"success": k == 2, "error": 0.03})
        sink.log_points("visual/P", np.random.default_rng(k).random((5, 3)))
    sink.log_event("constraint wheel lifted", level="WARN")
    sink.close()
    sink.close()  # idempotent
    assert sink.unknown_joints == {"gripper", "tilt"}  # tilt is logged with each frame; the URDF lacks it

    reader = rrc.RrdReader(rrd)
    assert len(reader.store()) > 0  # store() reads the footer's manifest, which close() must have written
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    chunks = reader.stream().to_chunks()
    entities = {c.entity_path for c in chunks}
    assert {"/camera/left/image", "/camera/right/image", "/camera/left/ball", "/train/R1/mae", "/events",
            "/joints/head/pan", "/grasp/log", "/grasp/success", "/visual/P",
            "/robot/joint_transforms/head_pan"} <= entities
    assert any(e.startswith("/robot/tiny") for e in entities)  # the URDF geometry
    assert len(_column(chunks, "/camera/left/image", "EncodedImage:blob")) == 3  # JPEG by default
    mae = [v[0] for v in _column(chunks, "/train/R1/mae", "Scalars:scalars")]
    assert mae == pytest.approx([0.5, 0.25, 0.5 / 3])
    texts = [v[0] for v in _column(chunks, "/events", "TextLog:text")]
    assert texts[:3] == [f"stage shoulder_elbow epoch {k}" for k in range(3)]
    assert [v[0] for v in _column(chunks, "/events", "TextLog:level")][-1] == "WARN"
    assert _column(chunks, "/camera/left/ball", "Boxes2D:centers")[0] == [pytest.approx([3.0, 4.0])]
    assert _column(chunks, "/camera/right/track", "Points2D:positions")[0] == [pytest.approx([2.2, 4.1])]
    assert [v[0] for v in _column(chunks, "/grasp/success", "Scalars:scalars")] == [0.0, 0.0, 1.0]
    quats = _column(chunks, "/robot/joint_transforms/head_pan", "Transform3D:quaternion")
    # Rotation about z by 0.2 rad at the last step: quaternion (x, y, z, w) = (0, 0, sin 0.1, cos 0.1).
    assert quats[-1][0] == pytest.approx([0, 0, math.sin(0.1), math.cos(0.1)], abs=1e-6)
    assert all("step" not in c.timeline_names for c in chunks), "no step timeline: it restarted every stage"


def test_a_reading_is_logged_again_only_when_it_changed(tmp_path):
    rrd = tmp_path / "recording.rrd"
    sink = RerunSink("save", path=rrd)
    for value in (0.5, np.float32(0.5), 0.5 + 1e-7, 0.51, float("nan"), float("nan"), 0.51):
        sink.log_joints("arm", {"elbow": value})
    sink.close()
    logged = [v[0] for v in _column(rrc.RrdReader(rrd).stream().to_chunks(), "/joints/arm/elbow", "Scalars:scalars")]
    assert logged[:2] == [0.5, 0.51] and all(math.isnan(v) for v in logged[2:4]) and logged[4:] == [0.51]


def test_image_thinning_and_jpeg(tmp_path):
    rrd = tmp_path / "thin.rrd"
    sink = RerunSink("save", path=rrd, image_every=2, jpeg_quality=80)
    rng = np.random.default_rng(0)
    for k in range(5):
        sink.set_time(k, k)
        img = rng.integers(0, 255, (30, 40, 3), dtype=np.uint8)
        sink.log_stereo(StereoFrame(img, img, k, k, {"pan": 0.0, "tilt": 0.0}),
                        (Detection(3.0, 4.0, 1.5, 7.0, (40, 30)), None))
    sink.close()
    chunks = rrc.RrdReader(rrd).stream().to_chunks()
    assert len(_column(chunks, "/camera/left/image", "EncodedImage:blob")) == 3  # frames 0, 2, 4
    assert len(_column(chunks, "/camera/left/ball", "Boxes2D:centers")) == 3  # with their images only
    with pytest.raises(ValueError, match="image_every"):
        RerunSink("save", path=tmp_path / "y.rrd", image_every=0)


def test_spawn_without_display_says_use_save(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("devlearn.recording.rerun_link.sys.platform", "linux")
    with pytest.raises(RerunSinkError) as info:
        RerunSink("spawn")
    msg = str(info.value)
    assert "\n" not in msg and "--rerun save" in msg and "display" in msg


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="needs a path"):
        RerunSink("save")
    with pytest.raises(ValueError, match="save, spawn, connect or serve"):
        RerunSink("stream")
    sink = RerunSink("save", path=tmp_path / "x.rrd")
    with pytest.raises(FileNotFoundError, match="nope.urdf"):
        sink.log_robot_model(tmp_path / "nope.urdf")
    sink.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_curves_get_one_point_per_epoch_and_nothing_else(tmp_path):
    rrd = tmp_path / "c.rrd"
    sink = RerunSink("save", path=rrd)
    for epoch in (1, 2, 3):
        sink.set_epoch(epoch)
        sink.set_time(5.0, 0)  # training does not move the robot clock
        sink.log_scalar("lcas/shoulder_elbow/G", 1.0 / epoch)
    sink.begin_try()
    sink.log_scalar("samples/hand_eye", 1)
    sink.close()
    chunks = rrc.RrdReader(rrd).stream().to_chunks()
    curve = [c for c in chunks if c.entity_path == "/lcas/shoulder_elbow/G"]
    assert {n for c in curve for n in c.timeline_names} == {"epoch", "sim_time"}
    assert sorted(e for c in curve for e in c.to_record_batch().column("epoch").to_pylist()) == [1, 2, 3]
    samples = [c for c in chunks if c.entity_path == "/samples/hand_eye"]
    assert "try" in samples[0].timeline_names


def test_an_unreachable_viewer_is_one_warning_and_the_file_is_still_written(tmp_path):
    warnings = []
    rrd = tmp_path / "r.rrd"
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"  # nothing listens there
    sink = RerunSink("connect", path=rrd, url=url, warn=warnings.append, connect_timeout=0.5)
    sink.log_event("still recording")
    t0 = time.monotonic()
    sink.close()
    assert time.monotonic() - t0 < 15
    assert len(warnings) == 1 and "unreachable" in warnings[0] and "\n" not in warnings[0]
    assert "/events" in {c.entity_path for c in rrc.RrdReader(rrd).stream().to_chunks()}


def _listening_addresses(port: int) -> set[str]:
    """Local addresses listening on ``port`` (Linux /proc/net/tcp, IPv4)."""
    found = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        address, hexport = local.split(":")
        if int(hexport, 16) == port and state == "0A":
            found.add(".".join(str(int(address[i:i + 2], 16)) for i in (6, 4, 2, 0)))
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads Linux's socket table")
def test_serve_listens_on_loopback_only_by_default_and_writes_the_file(tmp_path, monkeypatch):
    port = _free_port()
    monkeypatch.setattr("devlearn.recording.rerun_link.DEFAULT_PORT", port)
    sink = RerunSink("serve", path=tmp_path / "s.rrd")
    try:
        assert sink.url == f"rerun+http://127.0.0.1:{port}/proxy"
        deadline = time.monotonic() + 5
        while not _listening_addresses(port) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _listening_addresses(port) == {"127.0.0.1"}
        with pytest.raises(RerunSinkError, match="already in use"):
            RerunSink("serve", path=tmp_path / "t.rrd", bind=("127.0.0.1", port))
        sink.log_event("served")
    finally:
        sink.close()
    assert (tmp_path / "s.rrd").stat().st_size > 0


def test_serve_on_a_port_bound_but_not_listening_is_refused_and_writes_nothing(tmp_path):
    with socket.socket() as holder:  # holds the port without listening: connections are refused
        holder.bind(("127.0.0.1", 0))
        port = holder.getsockname()[1]
        with pytest.raises(RerunSinkError, match=f"cannot listen at 127.0.0.1:{port} .*--rerun-bind"):
            RerunSink("serve", path=tmp_path / "s.rrd", bind=("127.0.0.1", port))
    assert list(tmp_path.iterdir()) == []


def test_grasp_records_are_rounded():
    from devlearn.recording.rerun_sink import _fmt

    assert _fmt([0.48069133533800046, 0.1]) == "[0.481, 0.100]"
    assert _fmt({"shoulder": 0.123456}) == "{shoulder: 0.123}"


def _saving_viewer(port: int, out: Path):
    """A headless Rerun viewer on loopback that saves what it receives (a stand-in for the operator's)."""
    import os
    import signal
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "rerun", "--bind", "127.0.0.1", "--port", str(port),
                             "--save", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            break
        except OSError:
            time.sleep(0.1)
    return proc, lambda: (os.killpg(proc.pid, signal.SIGKILL), proc.wait())


def test_a_viewer_that_dies_mid_run_costs_one_warning_and_no_hang(tmp_path):
    port = _free_port()
    viewer, kill = _saving_viewer(port, tmp_path / "viewer.rrd")
    warnings = []
    try:
        sink = RerunSink("connect", path=tmp_path / "r.rrd", url=f"rerun+http://127.0.0.1:{port}/proxy",
                         warn=warnings.append, flush_timeout=3)
        sink.log_event("before")
        time.sleep(2.5)  # one batch reaches the viewer
    finally:
        kill()
    for k in range(100):
        sink.log_scalar("after", k)
        sink.log_points("cloud", np.random.default_rng(k).random((50, 3)))
    t0 = time.monotonic()
    sink.close()
    assert time.monotonic() - t0 < 20
    assert len(warnings) <= 1 and all("\n" not in w for w in warnings)
    entities = {c.entity_path for c in rrc.RrdReader(tmp_path / "r.rrd").stream().to_chunks()}
    assert {"/events", "/after", "/cloud"} <= entities, "the file keeps everything"


def test_spawn_starts_the_viewer_on_loopback(tmp_path, monkeypatch):
    started = []

    class FakeViewer:  # records the command instead of opening a window
        def __init__(self, cmd, **kwargs):
            started.append(cmd)

        def poll(self):
            return 1  # exited at once, as a viewer without a display does

    port = _free_port()
    monkeypatch.setattr("devlearn.recording.rerun_link.has_display", lambda: True)
    monkeypatch.setattr("devlearn.recording.rerun_link.subprocess.Popen", FakeViewer)
    monkeypatch.setattr("devlearn.recording.rerun_link.DEFAULT_PORT", port)
    warnings = []
    sink = RerunSink("spawn", path=tmp_path / "v.rrd", warn=warnings.append, connect_timeout=0.2)
    monkeypatch.undo()  # close() runs Rerun's compactor as a real process
    sink.close()
    assert started and started[0][started[0].index("--bind") + 1] == "127.0.0.1"
    assert started[0][started[0].index("--port") + 1] == str(port)
    assert len(warnings) == 1 and "unreachable" in warnings[0]  # the fake never listens: file only
    assert (tmp_path / "v.rrd").stat().st_size > 0


def test_run_with_serve_on_a_port_it_cannot_listen_at_makes_no_run_folder(tmp_path, capsys):
    from devlearn.app.cli import main

    tiny = Path(__file__).parents[1] / "e2e" / "tiny.toml"
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        port = holder.getsockname()[1]
        argv = ["--profile", str(tiny), "--out", str(tmp_path / "run"), "--rerun", "serve", "--rerun-bind",
                f"127.0.0.1:{port}"]
        assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"cannot listen at 127.0.0.1:{port}" in err[0], err
    assert not (tmp_path / "run").exists()
