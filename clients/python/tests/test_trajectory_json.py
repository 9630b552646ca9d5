"""trajectory_from_json reads the proto3 JSON trajectories of shared/data."""

import json
import os
from pathlib import Path

import pytest

from conftest import position_at
from fwav_client import trajectory_from_json

# <repo>/../shared/data (as the Rust tests read it), or FWAV_SHARED_DATA.
SHARED = os.environ.get("FWAV_SHARED_DATA") or str(Path(__file__).resolve().parents[3] / ".." / "shared" / "data")
DATA = Path(SHARED) / "trajectories"


def data_file(name):
    path = (DATA / name).resolve()
    if not path.is_file():
        pytest.fail(f"reference data missing: {path} (../shared/data beside the repository, or set FWAV_SHARED_DATA)")
    return path


def test_line_reference_is_x_equals_0p4_t():
    traj = trajectory_from_json(str(data_file("line-0p4mps.json")))
    assert [s.duration_s for s in traj.segments] == [10.0]
    assert position_at(traj, 5.0) == pytest.approx((2.0, 0.0, 0.0))
    assert position_at(traj, 10.0) == pytest.approx((4.0, 0.0, 0.0))


def test_wall_case_has_two_segments_of_two_seconds():
    traj = trajectory_from_json(str(data_file("case-b-wall.json")))
    assert [s.duration_s for s in traj.segments] == [2.0, 2.0]


def test_path_string_and_dict_parse_alike():
    path = data_file("case-c-waypoints.json")
    text = path.read_text(encoding="utf-8")
    from_path = trajectory_from_json(str(path))
    assert trajectory_from_json(text) == from_path
    assert trajectory_from_json(json.loads(text)) == from_path
    assert [s.duration_s for s in from_path.segments] == [4.0, 4.0, 4.0]
    # Joints are continuous in position.
    for a, b in zip(from_path.segments, from_path.segments[1:]):
        end = position_at(type(from_path)(segments=[a]), a.duration_s)
        start = position_at(type(from_path)(segments=[b]), 0.0)
        assert end == pytest.approx(start, abs=1e-6)
