"""`flightcore offboard` arguments, connection URLs and trajectory files (no vehicle needed)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from flightcore.offboard import LinkError
from flightcore.trajectory import load_trajectory_file
from mavlink_bridge.offboard_client import mavutil_address
from tests.sitl.sitl_harness import REPO


@pytest.mark.parametrize(
    "url, want",
    [
        ("udpin:0.0.0.0:14540", ("udpin:0.0.0.0:14540", None)),
        ("udp://:14540", ("udpin:0.0.0.0:14540", None)),
        ("udpout://192.168.1.10:14580", ("udpout:192.168.1.10:14580", None)),
        ("tcp:127.0.0.1:5760", ("tcp:127.0.0.1:5760", None)),
        ("serial:/dev/ttyAMA0:921600", ("/dev/ttyAMA0", 921600)),
        ("serial:///dev/ttyUSB0:57600", ("/dev/ttyUSB0", 57600)),
        ("/dev/ttyACM0", ("/dev/ttyACM0", 57600)),
    ],
)
def test_connection_urls(url, want):
    assert mavutil_address(url) == want


@pytest.mark.parametrize("url", ["", "udp:nohost", "http://x:1", "serial:"])
def test_bad_urls_are_named(url):
    with pytest.raises(LinkError, match=r"not understood|empty"):
        mavutil_address(url)


def test_trajectory_table_csv_and_json(tmp_path):
    csv_text = "t_s,x_m,y_m,z_m,yaw_rad\n0,0,0,0,0\n4,0,0,3,0\n10,6,0,3,0.5\n\nt0_s,tf_s,axis\n"
    (tmp_path / "t.csv").write_text(csv_text)
    traj = load_trajectory_file(tmp_path / "t.csv")
    assert traj.duration_s == 10.0 and traj.sample(10.0).position_m == pytest.approx((6.0, 0.0, 3.0))
    (tmp_path / "t.json").write_text(
        '{"waypoints": [{"t_s": 0, "x_m": 0, "y_m": 0, "z_m": 0}, {"t_s": 5, "x_m": 1, "y_m": 2, "z_m": 3}]}'
    )
    assert load_trajectory_file(tmp_path / "t.json").sample(5.0).position_m == pytest.approx((1, 2, 3))
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="t_s,x_m"):
        load_trajectory_file(tmp_path / "bad.csv")
    with pytest.raises(ValueError, match="cannot read"):
        load_trajectory_file(tmp_path / "missing.json")


def _cli(env, *args):
    return subprocess.run(
        [sys.executable, "-m", "flightcore.cli", "offboard", *args],
        cwd=REPO,
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (("--plan", "/nonexistent.json"), "cannot read"),
        (("--trajectory", "hover", "--hover-thrust", "2"), "hover-thrust"),
        (("--trajectory", "hover", "--controller", "nope"), "unknown controller"),
    ],
)
def test_bad_arguments_exit_2_with_the_reason(capsys, args, message):
    from flightcore.cli import main

    assert main(["offboard", "--connect", "udpin:127.0.0.1:9", *args]) == 2
    assert message in capsys.readouterr().err


def test_bad_url_exits_2(offboard_env):
    r = _cli(offboard_env, "--connect", "http://x:1", "--trajectory", "hover")
    assert r.returncode == 2 and "not understood" in r.stderr, r.stderr


def test_no_autopilot_exits_2(offboard_env):
    r = _cli(
        offboard_env, "--connect", "udpin:127.0.0.1:0", "--trajectory", "hover", "--connect-timeout", "1"
    )
    assert r.returncode == 2 and "no autopilot HEARTBEAT" in r.stderr, r.stderr


def test_delay_summary_reads_the_margin_off_the_sweep():
    from tools.reports.offboard_study import delay_summary

    rows = [
        {"controller": "fuzzy-stsmc", "rate_hz": 50.0, "delay_ms": d, "rms_x_m": x, "rms_y_m": 0.0}
        for d, x in ((0.0, 0.02), (10.0, 0.03), (20.0, 0.9), (40.0, 0.04))
    ]
    rows += [
        {"controller": "stsmc", "rate_hz": 100.0, "delay_ms": d, "rms_x_m": 0.01, "rms_y_m": 0.01}
        for d in (0.0, 10.0, 20.0, 40.0)
    ]
    s = delay_summary(rows)
    # the first delay past 2x ends the margin, even if a longer one happens to look better
    assert "fuzzy-stsmc up to 10 ms at 50 Hz" in s
    assert "stsmc up to 40 ms at 100 Hz" in s
    assert delay_summary([]) == ""
