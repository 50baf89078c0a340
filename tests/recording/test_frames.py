"""The micro run's recording opens clean in the viewer: every transform frame has one parent (the
viewer warns otherwise and drops one), and each eye's images keep one size for the whole stream."""

from collections import defaultdict

import cv2
import numpy as np

TRANSFORMS = ("Transform3D", "Pinhole")  # the archetypes that connect two frames


def implicit_frame(entity: str) -> str:
    return f"tf#{entity}"


def parent_entity(entity: str) -> str:
    return entity.rsplit("/", 1)[0] or "/"


def test_every_transform_frame_has_one_parent(recording):
    parents: dict[str, set[str]] = defaultdict(set)
    for entity, rows in recording.rows.items():
        for row in rows:
            for arch in TRANSFORMS:
                if not any(k.startswith(f"{arch}:") and v is not None for k, v in row.items()):
                    continue
                # A frame left unnamed is the entity's own, hung on its parent entity's.
                children = row.get(f"{arch}:child_frame") or [implicit_frame(entity)]
                ups = row.get(f"{arch}:parent_frame") or [implicit_frame(parent_entity(entity))]
                for child, up in zip(children, ups, strict=True):
                    parents[child].add(up)
    assert {"tf#/camera/left", "tf#/camera/right", "base_footprint", "tilt_link"} <= set(parents)
    assert {child: ups for child, ups in parents.items() if len(ups) > 1} == {}


def test_each_eye_streams_one_image_size(recording):
    for eye in ("left", "right"):
        sizes = {cv2.imdecode(np.frombuffer(bytes(blob[0]), np.uint8), cv2.IMREAD_COLOR).shape
                 for blob in recording.column(f"/camera/{eye}/image", "EncodedImage:blob")}
        resolution = recording.column(f"/camera/{eye}", "Pinhole:resolution")
        assert len(resolution) == 1 and f"/camera/{eye}" in recording.static
        width, height = resolution[0][0]
        assert sizes == {(height, width, 3)}
