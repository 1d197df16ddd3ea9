"""MAVLink 2 signing with the default per-link policy: the GCS link takes signed frames only, the
API link also takes unsigned ones (MAVSDK cannot sign); everything the vehicle sends is signed."""

from __future__ import annotations

from .sitl_harness import TEST_CONTROLLER, RawGcs, SitlProcess

KEY = bytes(range(32))
REQUEST_MESSAGE, AUTOPILOT_VERSION = 512, 148


def _request_version(gcs: RawGcs) -> int | None:
    try:
        return gcs.command(REQUEST_MESSAGE, AUTOPILOT_VERSION, timeout_s=1.0, retries=2)
    except TimeoutError:
        return None


def test_signed_gcs_link_and_unsigned_api_link():
    with SitlProcess("--controller", TEST_CONTROLLER, "--signing-key", KEY.hex(), speed=1.0) as vehicle:
        with RawGcs(vehicle.gcs_port) as unsigned_gcs:
            hb = unsigned_gcs.heartbeat()
            assert hb.get_msgbuf()[0] == 0xFD and hb.get_msgbuf()[2] & 0x01  # MAVLink 2, signed
            assert _request_version(unsigned_gcs) is None  # refused: unsigned on the GCS link
        with RawGcs(vehicle.gcs_port) as gcs:
            gcs.conn.setup_signing(KEY, sign_outgoing=True)
            assert _request_version(gcs) == 0  # MAV_RESULT_ACCEPTED
            assert gcs.conn.mav.signing.goodsig_count > 0 and gcs.conn.mav.signing.badsig_count == 0
        with RawGcs(vehicle.api_port) as api:  # MAVSDK's link: unsigned accepted
            assert _request_version(api) == 0
        with RawGcs(vehicle.gcs_port) as wrong:
            wrong.conn.setup_signing(bytes(32), sign_outgoing=True)  # another key
            assert _request_version(wrong) is None
        assert vehicle.stop() == 0
