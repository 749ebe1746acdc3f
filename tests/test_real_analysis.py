"""Analysing a real ROS 1 recording that is not a relay test ends in a clear error."""

import subprocess
import sys

import pytest
from helpers import SHARED

BAG = SHARED / "real_data" / "ros1" / "example.bag"
pytestmark = pytest.mark.skipif(
    not BAG.is_file(), reason=f"real recordings not found at {BAG.parent} (shared/ beside the repo)"
)


def test_teleop_commands_against_the_turtle_pose_are_no_relay_test(tmp_path):
    out = tmp_path / "r.json"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "relayid",
            "analyze",
            str(BAG),
            "--u",
            "/turtle1/cmd_vel.linear.x",
            "--y",
            "/turtle1/pose.linear_velocity",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert str(BAG) in lines[0] and "no relay test found" in lines[0]
    assert not out.exists()
