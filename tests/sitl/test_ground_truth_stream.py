"""sitl's ground truth (HIL_STATE_QUATERNION) is computed only while someone wants it: a link
streams it (SET_MESSAGE_INTERVAL) or a one-shot REQUEST_MESSAGE asks for it."""

from mavlink_bridge.commands import Command
from mavlink_bridge.server import CommandOutcome
from mavlink_bridge.telemetry import M
from sitl.app import VehicleApp
from sitl.config import AppConfig

TRUTH = M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION


def _app() -> VehicleApp:
    cfg = AppConfig(speed=0.0, network=True, gcs_port=1, api_port=1, gcs_bind_port=0, api_bind_port=0)
    return VehicleApp(cfg, status_stream=None)


def test_truth_only_while_streamed():
    with _app() as app:
        app.run_until(0.5)
        server, backend = app.server, app.server.backend
        assert not server.wants(TRUTH) and backend.telemetry().ground_truth is None  # off by default
        api = server.links[1]
        assert server.set_message_interval(api, TRUTH, 20_000) == CommandOutcome.ACCEPTED
        truth = backend.telemetry().ground_truth
        assert truth is not None and abs(truth.lat_deg - app.commander.frame.home_lat_deg) < 1e-3
        sent = api.counters.messages_out["HIL_STATE_QUATERNION"]
        app.run_until(1.0)
        assert api.counters.messages_out["HIL_STATE_QUATERNION"] >= sent + 20  # 50 Hz for 0.5 s
        assert server.set_message_interval(api, TRUTH, -1) == CommandOutcome.ACCEPTED
        assert backend.telemetry().ground_truth is None


def test_one_shot_request_takes_a_fresh_snapshot_with_the_truth():
    with _app() as app:
        app.run_until(0.5)
        server = app.server
        gcs = server.links[0]
        cmd = Command(M.MAV_CMD_REQUEST_MESSAGE, (float(TRUTH), 0, 0, 0, 0, 0, 0), (255, 190))
        assert server.request_message(gcs, TRUTH, cmd.params, cmd) == CommandOutcome.ACCEPTED
        assert not server.wants(TRUTH)  # only for that request
        server._flush_after_ack()  # the reply goes out after the ACK (poll does this per message)
        assert gcs.counters.messages_out["HIL_STATE_QUATERNION"] == 1


def test_system_time_is_stamped_when_built_with_the_wall_clock_at_boot():
    with _app() as app:
        app.run_until(0.5)
        server = app.server
        snap = server._snap
        assert snap is not None and snap.time_unix_usec == 0  # the snapshot is the backend's, uncopied
        msg = server._build(M.MAVLINK_MSG_ID_SYSTEM_TIME, snap)
        assert msg.time_unix_usec == server.unix_at_boot_usec + snap.time_boot_ms * 1000
        assert msg.time_boot_ms == snap.time_boot_ms
        gcs = server.links[0]
        cmd = Command(
            M.MAV_CMD_REQUEST_MESSAGE, (float(M.MAVLINK_MSG_ID_SYSTEM_TIME), 0, 0, 0, 0, 0, 0), (255, 190)
        )
        assert (
            server.request_message(gcs, M.MAVLINK_MSG_ID_SYSTEM_TIME, cmd.params, cmd)
            == CommandOutcome.ACCEPTED
        )
