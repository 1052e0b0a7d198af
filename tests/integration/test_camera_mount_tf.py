"""The camera's mount from TF: a chain of any depth gives the mount its single transform gives."""

from __future__ import annotations

import math
from pathlib import Path

from occfuse.core.frames import quat_multiply, quat_rotate
from occfuse.io.log_writer import LogWriter
from occfuse.io.logs import LogReader
from occfuse.stages.camera import _tf_mount
from occfuse.types import Transform


def _log(path: Path, transforms: list[Transform]) -> Path:
    with LogWriter(path) as w:
        w.write_transforms("/tf_static", transforms, 1)
    return path


def test_a_camera_on_a_chain_has_the_mount_of_its_direct_transform(tmp_path: Path) -> None:
    # the optical frame of a camera 0.75 m up, pitched 30 degrees down, looking 10 degrees left
    yaw, pitch = math.radians(10), math.radians(30)
    link_q = (0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2))
    link_q = quat_multiply((0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)), link_q)
    optical = (-0.5, 0.5, -0.5, 0.5)  # z forward, x right, y down in the link's frame
    link = Transform(0, "base_link", "camera_link", (0.1, 0.0, 0.75), link_q, True)
    opt = Transform(0, "camera_link", "camera", (0.0, 0.02, 0.0), optical, True)
    t = quat_rotate(link_q, opt.translation)
    direct = Transform(
        0,
        "base_link",
        "camera",
        (0.1 + t[0], t[1], 0.75 + t[2]),
        quat_multiply(link_q, optical),
        True,
    )
    chained = _tf_mount(LogReader(_log(tmp_path / "chain.mcap", [link, opt])))
    single = _tf_mount(LogReader(_log(tmp_path / "direct.mcap", [direct])))
    assert chained is not None and single is not None
    for a, b in zip(
        (chained.x, chained.y, chained.z, chained.yaw, chained.pitch),
        (single.x, single.y, single.z, single.yaw, single.pitch),
        strict=True,
    ):
        assert abs(a - b) < 1e-9
    assert abs(single.pitch - pitch) < 1e-9 and abs(single.yaw - yaw) < 1e-9
    assert abs(single.z - 0.75) < 1e-9
