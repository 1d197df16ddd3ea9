"""The vehicle app itself: --params files, gains as parameters, logs, console status, shutdown."""

from __future__ import annotations

import math
import re
import signal
import socket
import subprocess
import sys

import numpy as np
import pytest
from pymavlink import mavutil

from flightcore.api.ready_line import parse_ready_line
from flightcore.api.vehicle import FlightMode
from sitl.app import AppError, VehicleApp, load_params_file
from sitl.config import AppConfig
from sitl.flight_log import load_flight_log

from .sitl_harness import REPO, TEST_CONTROLLER, SitlProcess, free_udp_port, wait_for


def _cfg(**kw) -> AppConfig:
    base = dict(speed=0.0, network=False, controller=TEST_CONTROLLER, status_interval_s=0.0)
    base.update(kw)
    return AppConfig(**base)


def test_params_toml_sets_vehicle_and_mavlink_parameters(tmp_path):
    p = tmp_path / "v.toml"
    p.write_text("[vehicle]\nmass_kg = 0.8\n\n[parameters]\nMIS_TAKEOFF_ALT = 4.0\nNAV_DLL_ACT = 2\n")
    app = VehicleApp(_cfg(params_path=str(p)), status_stream=None, record=True)
    assert app.vehicle_params.mass_kg == 0.8 and app.plant.params.mass_kg == 0.8
    assert app.store["MIS_TAKEOFF_ALT"] == 4.0 and app.store["NAV_DLL_ACT"] == 2


def test_params_qgc_file_is_loaded_into_the_store(tmp_path):
    p = tmp_path / "v.params"
    p.write_text(
        "# Onboard parameters for Vehicle 1\n1\t1\tRTL_RETURN_ALT\t7.5\t9\n1\t1\tCOM_DL_LOSS_T\t12\t6\n"
    )
    app = VehicleApp(_cfg(params_path=str(p)), status_stream=None, record=True)
    assert app.store["RTL_RETURN_ALT"] == 7.5 and app.store["COM_DL_LOSS_T"] == 12


@pytest.mark.parametrize(
    "text, message",
    [
        ("[vehicle]\nmass_kg = -1\n", "mass_kg"),
        ("[vehicle]\nwings = 2\n", "wings"),
        ("[parameters]\nNO_SUCH_PARAM = 1\n", "NO_SUCH_PARAM"),
        ("[parameters]\nMIS_TAKEOFF_ALT = 'high'\n", "not a number"),
        ("[parameters]\nMIS_TAKEOFF_ALT = 5000\n", "MIS_TAKEOFF_ALT"),
        ("[gains]\nkp = 1\n", "unknown table"),
        ("this is = not toml [", "not valid TOML"),
    ],
)
def test_bad_params_files_are_refused_with_the_reason(tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(AppError, match=message) as exc:
        VehicleApp(_cfg(params_path=str(p)), status_stream=None, record=True)
    assert exc.value.exit_code == 2
    with pytest.raises(AppError, match="not found"):
        load_params_file(str(tmp_path / "missing.toml"))


def test_controller_gains_are_mavlink_parameters():
    app = VehicleApp(_cfg(), status_stream=None, record=True)
    kp_z = app.controller.base_gains["z"].kp
    assert app.store["FC_KP_Z"] == pytest.approx(kp_z)
    assert app.store.try_set("FC_KP_Z", 7.5) == ""
    assert app.controller.base_gains["z"].kp == 7.5
    # The gain type validates: Kd must stay > 0 (docs/thesis.md slip 4), the old value is kept.
    problem = app.store.try_set("FC_KD_Z", 0.0)
    assert "refused" in problem and app.store["FC_KD_Z"] == app.controller.base_gains["z"].kd > 0.0


@pytest.mark.parametrize("controller, estimator", [("stsmc", "ekf"), ("fuzzy-stsmc", "truth")])
def test_takeoff_hover_and_land_in_process(controller, estimator):
    app = VehicleApp(_cfg(controller=controller, estimator=estimator), status_stream=None, record=True)
    app.run_until(2.0)
    c = app.commander
    assert c.arm().result == 0 and c.takeoff().result == 0
    app.run_for(12.0)
    st = app.plant.state
    assert c.mode == FlightMode.AUTO_LOITER
    assert st.position_m[2] == pytest.approx(app.store["MIS_TAKEOFF_ALT"], abs=0.15)
    assert math.hypot(*st.position_m[:2]) < 0.5
    assert c.land().result == 0
    app.run_for(15.0, until=lambda: not c.armed)
    assert not c.armed and app.plant.state.position_m[2] < 0.05
    log = app.log_arrays()
    assert log["gain_names"].size == log["gains"].shape[1] > 0
    assert np.isfinite(log["u"][log["armed"] & np.isfinite(log["ref_position"][:, 0])]).all()
    assert "AUTO.LOITER" in app.status_line()


def test_truth_estimator_flies_on_the_true_state():
    app = VehicleApp(_cfg(estimator="truth", sensor_noise="none"), status_stream=None, record=True)
    app.run_for(0.02)
    assert app.commander.arm().result == 0
    app.commander.takeoff()
    app.run_for(8.0)
    log = app.log_arrays()
    assert np.array_equal(log["est_position"], log["position"])


def test_a_port_in_use_is_a_clear_error_with_status_1():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        taken = s.getsockname()[1]
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "sitl.cli",
                "run",
                "--controller",
                TEST_CONTROLLER,
                "--gcs-bind-port",
                str(taken),
                "--gcs-port",
                str(free_udp_port()),
                "--api-port",
                str(free_udp_port()),
                "--api-bind-port",
                "0",
            ],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert proc.returncode == 1
    assert f"cannot bind UDP 127.0.0.1:{taken}" in proc.stderr and "--instance" in proc.stderr


def test_instance_n_binds_px4_ports_plus_n():
    gcs_port = free_udp_port()
    cfg = AppConfig(
        instance=7,
        speed=0.0,
        controller=TEST_CONTROLLER,
        status_interval_s=0.0,
        gcs_port=gcs_port,
        api_port=free_udp_port(),
    )
    listener = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255)
    with VehicleApp(cfg, status_stream=None, record=True) as app:
        app.run_for(1.5)
        hb = listener.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        listener.close()
        assert hb is not None and hb.get_srcSystem() == 8 and hb.autopilot == 12
        assert app.server.link("gcs").local_address[1] == 18577
        assert app.server.link("api").local_address[1] == 14587
        assert "sysid=8 gcs=127.0.0.1:18577" in app.ready_line()
        ready = parse_ready_line(app.ready_line())  # the parser the harnesses and the demo use
        assert ready is not None and ready.program == "sitl" and ready.system_id == 8
        assert ready.gcs_local == ("127.0.0.1", 18577) and ready.api_local == ("127.0.0.1", 14587)
        assert ready.gcs_remote == ("127.0.0.1", gcs_port)
        assert app.server.system_id == 8  # PX4: MAV_SYS_ID = instance + 1


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_stops_cleanly_and_flushes_both_logs(tmp_path, sig):
    tlog, log = tmp_path / "f.tlog", tmp_path / "f.npz"
    with SitlProcess("--tlog", str(tlog), "--log", str(log), speed=1.0) as v:  # defaults: stsmc, EKF
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{v.gcs_port}", source_system=255)
        try:
            assert conn.wait_heartbeat(timeout=10) is not None
        finally:
            conn.close()
        wait_for(lambda: len(v.grep(r"^sitl t=")) >= 2, 10.0, what="two status lines")
        assert v.stop(sig) == 0
    status = v.grep(r"^sitl t=")
    assert "AUTO.LOITER" in status[-1] and "disarmed" in status[-1] and "batt" in status[-1]
    stopped = v.grep(r"sitl: stopped at t=")
    assert stopped
    stop_t_s = float(re.search(r"stopped at t=([0-9.]+) s", stopped[-1]).group(1))
    # The .tlog reads back with pymavlink (as MAVExplorer does): heartbeats from 1/1.
    mlog = mavutil.mavlink_connection(str(tlog))
    beats = 0
    while (m := mlog.recv_match(type="HEARTBEAT")) is not None:
        beats += m.get_srcSystem() == 1 and m.get_srcComponent() == 1
    assert beats >= 2
    data = load_flight_log(log)
    # Flushed: every 10 ms row up to the simulated time the vehicle says it stopped at (printed to
    # 0.1 s), however far the vehicle got in wall time before the signal.
    assert data["t"][1] - data["t"][0] == pytest.approx(0.01)
    assert stop_t_s >= 1.0 and data["t"][-1] == pytest.approx(stop_t_s, abs=0.06)
    assert len(data["t"]) == pytest.approx((data["t"][-1] - data["t"][0]) / 0.01 + 1, abs=1)
    assert data["meta"]["estimator"] == "ekf" and str(data["controller"]) == AppConfig().controller


def test_flight_log_npz_and_csv_and_sitl_plot(tmp_path, capsys):
    from sitl.cli import main
    from sitl.flight_log import read_simlog

    npz, csv = tmp_path / "f.npz", tmp_path / "f.csv"
    for path in (npz, csv):
        app = VehicleApp(_cfg(estimator="truth", log_path=str(path), log_rate_hz=50.0), status_stream=None)
        app.run_for(0.02)  # the commander arms only once the estimator has reported healthy
        assert app.commander.arm().result == 0
        app.commander.takeoff()
        app.run_for(5.98)
        app.close()
    log = read_simlog(npz)
    assert len(log.t) == 300 and log.t[1] == pytest.approx(0.02)
    assert np.nanmax(log.position[:, 2]) > 2.0 and log.controller == TEST_CONTROLLER
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "x", "y", "z"] and "u1" in header and "kp_x" in header
    assert main(["plot", str(npz), "--out", str(tmp_path / "png")]) == 0
    out = capsys.readouterr().out
    assert "AUTO_TAKEOFF" in out and "rms_m" in out
    assert (tmp_path / "png" / "tracking.png").stat().st_size > 10_000
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a log")
    assert main(["plot", str(bad)]) == 2
    assert "not a readable sitl flight log" in capsys.readouterr().err
