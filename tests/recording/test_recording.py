"""A micro run's recording, read back with Rerun's reader: timelines, views, images, the 3-D robot."""

import math
import re
from fnmatch import fnmatchcase

import pytest

from devlearn.recording.rerun_sink import default_blueprint


def views(part):
    """Every view of a blueprint part (containers nest)."""
    if hasattr(part, "root_container"):
        part = part.root_container
    if hasattr(part, "origin"):
        yield part
        return
    for child in part.contents:
        yield from views(child)


def matches(expression: str, entity: str) -> bool:
    pattern = "/" + expression.strip("/")
    if pattern.endswith("/**"):
        base = pattern[:-3]
        return entity == base or entity.startswith(base + "/") or fnmatchcase(entity, base + "/*")
    return fnmatchcase(entity, pattern)


def test_the_file_holds_the_recording_and_its_blueprint(recording):
    assert recording.blueprints == 1
    assert default_blueprint().time_panel.timeline == "epoch"


def test_every_view_of_the_default_blueprint_shows_logged_entities(recording):
    entities = [e for e, rows in recording.rows.items() if rows]
    checked = 0
    for view in views(default_blueprint()):
        origin = str(view.origin).strip("/")
        contents = view.contents if isinstance(view.contents, list) else [view.contents]
        for expression in (str(c).replace("$origin", origin) for c in contents):
            if expression.lstrip().startswith("-"):
                continue
            hits = [e for e in entities if matches(expression, e)]
            assert hits, f"view {view.name!r}: {expression!r} matches nothing in {sorted(entities)[:40]}"
            checked += 1
    assert checked >= 12


def test_each_stage_has_one_G_point_per_epoch_on_a_global_epoch_timeline(recording, micro_run):
    last = 0
    for stage in micro_run["report"]["stages"]:
        points = recording.timed(f"/lcas/{stage['constraint']}/G", "epoch", "Scalars:scalars")
        epochs = [e for e, _ in points]
        assert len(set(epochs)) == len(epochs) == stage["epochs"], stage["constraint"]
        assert epochs == list(range(last + 1, last + 1 + stage["epochs"])), "epochs run on across stages"
        assert [v[0] for _, v in points] == pytest.approx(stage["G"])
        last = epochs[-1]


def test_network_errors_train_and_test_per_epoch(recording, micro_run):
    stages = {s["constraint"]: s for s in micro_run["report"]["stages"]}
    for entity, stage in (("/networks/R1/hand_eye", "shoulder_elbow"), ("/networks/R1/near_body", "wrist_gripper"),
                          ("/networks/R2", "wheel")):
        for kind in ("train_error", "test_error"):
            epochs = [e for e, _ in recording.timed(f"{entity}_{kind}" if "R1" in entity else f"{entity}/{kind}",
                                                    "epoch", "Scalars:scalars")]
            assert len(epochs) == len(set(epochs)) == stages[stage]["epochs"], (entity, kind)


def test_images_are_jpeg_and_every_one_has_its_detections_at_the_same_time(recording):
    for eye in ("left", "right"):
        kinds = recording.column(f"/camera/{eye}/image", "EncodedImage:media_type")
        assert kinds and {k[0] for k in kinds} == {"image/jpeg"}
        images = [t for t, _ in recording.timed(f"/camera/{eye}/image", "sim_time", "EncodedImage:blob")]
        balls = [t for t, _ in recording.timed(f"/camera/{eye}/ball", "sim_time", "Boxes2D:centers")]
        assert images == balls
        assert recording.column(f"/camera/{eye}", "Pinhole:image_from_camera"), "a frustum per eye"


def test_the_3d_robot_at_an_image_time_has_the_joint_readings_logged_with_the_image(recording):
    # pan turns about +z and tilt about -y in the URDF: the quaternion's axis part carries the sign.
    for joint in ("pan", "tilt"):
        poses = recording.timed(f"/robot/joint_transforms/{joint}", "sim_time", "Transform3D:quaternion")
        readings = recording.timed(f"/joints/head/{joint}", "sim_time", "Scalars:scalars")
        times = [t for t, _ in recording.timed("/camera/left/image", "sim_time", "EncodedImage:blob")]
        assert len(times) > 20
        for t in times[:: max(1, len(times) // 40)]:
            # Unchanged values are not logged again: both are read latest-at t, as the viewer does.
            x, y, z, w = [q for tq, q in poses if tq <= t][-1][0]
            reading = [v for tr, v in readings if tr <= t][-1][0]
            along = z if joint == "pan" else -y
            assert 2 * math.atan2(along, w) == pytest.approx(reading, abs=1e-5), (joint, t)


def test_the_world_has_a_floor_a_moving_chassis_and_the_sim_truth(recording):
    assert "/world/floor" in recording.static
    xs = {round(v[0][0], 3) for v in recording.column("/world/chassis", "Transform3D:translation")}
    assert len(xs) > 3, "the chassis moves by dead reckoning in the mobile stage"
    assert recording.column("/sim/truth/toys", "Points3D:positions")
    assert recording.column("/robot/joint_transforms/front_left_wheel_joint", "Transform3D:quaternion")
    assert recording.column("/estimate/toy", "Points3D:positions"), "the learner's estimate at each grasp"


def test_sample_tries_and_evaluation_grasps_are_on_the_try_sequence(recording, micro_run):
    samples = [t for t, _ in recording.timed("/samples/hand_eye", "try", "Scalars:scalars")]
    assert len(samples) == micro_run["report"]["stages"][2]["samples"] and samples == sorted(set(samples))
    grasps = recording.timed("/grasp/log", "try", "TextLog:text")
    assert len({t for t, _ in grasps}) == len(grasps) >= 1
    for _, text in grasps:
        assert not re.search(r"\d\.\d{4,}", text[0]), text  # floats are rounded


def test_the_terminal_piped_has_no_carriage_returns_and_says_where_the_recording_is(micro_run):
    assert "\r" not in micro_run["stderr"] and "\r" not in micro_run["stdout"]
    assert "hand-eye samples 16/16" in micro_run["stderr"]
    assert f"devlearn view {micro_run['dir']}" in micro_run["stdout"].replace("\n", "")
    assert "{" not in micro_run["stderr"], "misses are words, not a dict"
