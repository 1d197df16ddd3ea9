"""End to end over UDP: `flightcore offboard` (a subprocess, pymavlink link) flies `sitl run` (a
subprocess, --speed 2) on SET_ATTITUDE_TARGET, a pymavlink ground station watching; Ctrl-C and a
frozen companion (offboard loss, PX4's COM_OF_LOSS_T side) each end in HOLD or LAND, with the
default fuzzy-stsmc position loop.

The tracking flight uses `--controller stsmc`: here the companion's loop delay is wall-clock
scheduling on a shared machine (at load 20 on 2 cores it reaches tens of ms, at --speed 2 twice
that in vehicle time), beyond the delay margins docs/offboard.md ("Delay") measures for the
position loops; stsmc is the one that was seen to keep tracking under that load. fuzzy-stsmc's
tracking is asserted in simulated time in test_offboard_session.py.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

from tests.sitl.sitl_harness import REPO, RawGcs, SitlProcess

SPEED = 2.0
OFFBOARD_MODE = 393216  # PX4 custom_mode 6/0
HOLD_MODE = 50593792  # AUTO.LOITER 4/3
LAND_MODE = 100925440  # AUTO.LAND 4/6


def companion(sitl, env, *args):
    cmd = [
        sys.executable,
        "-m",
        "flightcore.cli",
        "offboard",
        "--connect",
        f"udpin:127.0.0.1:{sitl.api_port}",
        "--json",
        *args,
    ]
    return subprocess.Popen(
        cmd, cwd=REPO, env={**os.environ, **env}, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def finish(proc, timeout_s=60.0):
    out, err = proc.communicate(timeout=timeout_s)
    return proc.returncode, out, err


def test_flightcore_offboard_flies_the_spiral_on_sitl_run(offboard_env):
    with SitlProcess("--quiet", speed=SPEED) as sitl:
        rc, out, err = finish(
            companion(
                sitl,
                offboard_env,
                "--trajectory",
                "spiral-cylinder",
                "--duration",
                "6",
                "--controller",
                "stsmc",
            ),
            90.0,
        )
    assert rc == 0, err
    r = json.loads(out)
    assert r["completed"] and r["end_mode"] == "AUTO_LAND"
    assert 45.0 <= r["setpoint_rate_hz"] <= 105.0
    for axis in "xyz":
        assert r["tracking"][axis]["rms_m"] < 0.5, r["tracking"]
    assert "autopilot in OFFBOARD" in err and "armed" in err


def _in_offboard_and_up(gcs, min_alt_m, timeout_s):
    gcs.wait("HEARTBEAT", lambda m: m.custom_mode == OFFBOARD_MODE, timeout_s)
    gcs.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > min_alt_m * 1000, timeout_s)


def test_ctrl_c_ends_in_hold(offboard_env):
    with SitlProcess("--quiet", speed=SPEED) as sitl, RawGcs(sitl.gcs_port, speed=SPEED) as gcs:
        proc = companion(sitl, offboard_env, "--trajectory", "square")
        _in_offboard_and_up(gcs, 3.0, 60.0)
        mark = gcs.mark()
        proc.send_signal(signal.SIGINT)
        rc, out, err = finish(proc, 30.0)
        assert rc == 130, err
        assert "Ctrl-C; commanding HOLD" in err
        gcs.wait("HEARTBEAT", lambda m: m.custom_mode == HOLD_MODE and m.base_mode & 128, 10.0, since=mark)
        pos = gcs.wait("GLOBAL_POSITION_INT", timeout_s=5.0)
        assert pos.relative_alt > 2000  # hovering in Hold, not falling


def test_frozen_companion_offboard_loss_lands(offboard_env, tmp_path):
    params = tmp_path / "p.toml"
    params.write_text("[parameters]\nCOM_OBL_RC_ACT = 4\n")  # offboard loss -> Land
    with (
        SitlProcess("--quiet", "--params", str(params), speed=SPEED) as sitl,
        RawGcs(sitl.gcs_port, speed=SPEED) as gcs,
    ):
        proc = companion(sitl, offboard_env, "--trajectory", "square")
        _in_offboard_and_up(gcs, 3.0, 60.0)
        mark = gcs.mark()
        proc.send_signal(signal.SIGSTOP)  # the companion freezes: no more setpoints
        try:
            text = gcs.wait("STATUSTEXT", lambda m: "no offboard setpoint" in m.text, 10.0, since=mark)
            assert text.text.startswith("Failsafe: no offboard setpoint for 1.0 s")  # COM_OF_LOSS_T
            gcs.wait("HEARTBEAT", lambda m: m.custom_mode == LAND_MODE, 5.0, since=mark)
        finally:
            proc.send_signal(signal.SIGCONT)
        rc, out, err = finish(proc, 30.0)
        assert rc == 1, err
        r = json.loads(out)
        assert not r["completed"] and "left OFFBOARD (now AUTO_LAND)" in r["reason"]
        assert r["end_mode"] == "AUTO_LAND"
