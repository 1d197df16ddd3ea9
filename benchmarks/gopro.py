"""What goes over the wire per photo with a HERO9, and how long a photo takes, through `--camera gopro`
(GoPro's SDK) against the fake HERO9. Runs in the SDK's venv:

    .venv-gopro/bin/python -m benchmarks.gopro [--shots 5] [--encoding 0.5] [--json] [--out docs/capture_gopro_bench.md]

(`--out X.md` also writes X.json, the results the page is rendered from.)

Drives `SdkGoProCamera` through `configure` and N shots + downloads on the loopback fake
(`survey.capture.gopro.fake`, plugged into the SDK's BLE/Wi-Fi seams by `sdk_loopback`). Reports,
for one shot, every BLE packet written and notified (characteristic, hex) and every HTTP request;
the BLE bytes written per shot; the median time per shot split into shutter -> acknowledged,
acknowledged -> new file known (the fake's encoding time is `--encoding`; a real HERO9's is
unmeasured), and the download; the opening, with the COHN workaround and without it against the
pre-COHN answer (bounded by `--cohn-bound`). The fake is not a camera: the byte sequence is the
SDK's against the documented one, the times are this computer's protocol overhead plus the fake's
encoding.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path
from typing import Any

from survey.capture.gopro.fake import FakeHero9
from survey.capture.port import CameraError
from tools.docs.gopro_bench_doc import to_markdown

KEEP_ALIVE = ("5b:01:42", "02:5b:00")  # left out of the per-shot log (they run on their own clock)


def _camera(fake: FakeHero9, **kw: Any) -> Any:
    from survey.capture.gopro.sdk_backend import SdkGoProCamera
    from survey.capture.gopro.sdk_loopback import JoinedWifi, fake_ble_adapter

    return SdkGoProCamera(
        http_base_url=fake.url, ble_adapter=fake_ble_adapter(fake), wifi_adapter=JoinedWifi, **kw
    )


def _ble_bytes_written(wire: list[str]) -> int:
    return sum(len(w.split(" -> ")[1].split(":")) for w in wire if " -> " in w)


def run(shots: int = 5, encoding_s: float = 0.5, cohn_bound_s: float = 5.0) -> dict[str, Any]:
    out: dict[str, Any] = {
        "shots": [],
        "encoding_s": encoding_s,
        "sdk": f"open-gopro {version('open-gopro')}",
    }
    with FakeHero9(encoding_s=encoding_s) as fake, tempfile.TemporaryDirectory() as tmp:
        cam = _camera(fake, open_timeout_s=10.0)
        t = time.monotonic()
        cam.configure()
        out["open_s"] = time.monotonic() - t
        out["open_wire"] = list(cam.wire)
        out["cohn_queries_with_workaround"] = fake.cohn_queries
        for i in range(shots):
            n0 = len(cam.wire)
            t0 = time.monotonic()
            shot = cam.trigger(i)
            t1 = time.monotonic()
            cam.fetch(shot, Path(tmp) / f"{i}.jpg")
            t2 = time.monotonic()
            wire = [w for w in cam.wire[n0:] if not w.endswith(KEEP_ALIVE)]
            out["shots"].append(
                {
                    "file": shot.camera_file,
                    "bytes": shot.size_bytes,
                    "wire": wire,
                    "ble_bytes_written": _ble_bytes_written(wire),
                    "shutter_to_ack_s": shot.ack_mono_s - shot.trigger_mono_s,
                    "ack_to_file_s": shot.taken_mono_s - shot.ack_mono_s,
                    "trigger_s": t1 - t0,
                    "download_s": t2 - t1,
                    "total_s": t2 - t0,
                }
            )
        out["keep_alives"] = fake.keep_alives
        out["http_refused_while_encoding"] = fake.http_refused_while_encoding
        cam.close()
    # open() without the COHN workaround, the camera answering the COHN query the pre-COHN way
    with FakeHero9(encoding_s=encoding_s, cohn_reply="error") as fake:
        cam = _camera(fake, open_timeout_s=cohn_bound_s, cohn_workaround=False)
        t = time.monotonic()
        try:
            cam.configure()
            out["no_workaround"] = {"opened": True, "s": time.monotonic() - t, "error": ""}
        except CameraError as exc:
            out["no_workaround"] = {"opened": False, "s": time.monotonic() - t, "error": str(exc)}
        out["no_workaround"]["bound_s"] = cohn_bound_s
        cam.close()
    s = out["shots"]
    out["median"] = {
        k: statistics.median(x[k] for x in s)
        for k in ("shutter_to_ack_s", "ack_to_file_s", "trigger_s", "download_s", "total_s")
    }
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.gopro", description=__doc__.split("\n\n")[0])
    p.add_argument("--shots", type=int, default=5)
    p.add_argument(
        "--encoding", type=float, default=0.5, metavar="S", help="the fake's encoding time (0.5 s)"
    )
    p.add_argument(
        "--cohn-bound",
        type=float,
        default=5.0,
        metavar="S",
        help="open() timeout for the run without the COHN workaround (5 s)",
    )
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", metavar="FILE.md", help="also write the Markdown page here")
    a = p.parse_args(argv)
    if a.shots < 1 or a.encoding < 0 or a.cohn_bound <= 0:
        p.error("--shots must be >= 1, --encoding >= 0 and --cohn-bound > 0")
    try:
        import open_gopro  # noqa: F401
    except ImportError:
        print(
            "benchmarks.gopro drives GoPro's SDK: run it in its venv (make setup-gopro; "
            ".venv-gopro/bin/python -m benchmarks.gopro)",
            file=sys.stderr,
        )
        return 2
    r = run(a.shots, a.encoding, a.cohn_bound)
    cmd = (
        ".venv-gopro/bin/python -m benchmarks.gopro"
        + (f" --shots {a.shots}" if a.shots != 5 else "")
        + (f" --encoding {a.encoding:g}" if a.encoding != 0.5 else "")
        + (f" --cohn-bound {a.cohn_bound:g}" if a.cohn_bound != 5.0 else "")
        + (f" --out {a.out}" if a.out else "")
    )
    md = to_markdown(r, cmd)
    if a.out:
        # the page and the results it was written from (tests/tools: the page renders back from them)
        Path(a.out).write_text(md, encoding="utf-8")
        Path(a.out).with_suffix(".json").write_text(json.dumps({"command": cmd, **r}, indent=1) + "\n")
    print(json.dumps(r, indent=2) if a.json else md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
