"""What goes over the wire per photo with a HERO9, and how long a photo takes, against the fake HERO9.

    python -m benchmarks.gopro [--shots 5] [--encoding 0.5] [--json] [--out docs/capture_gopro_bench.md]

Drives `GoProCamera` (the `--camera gopro` backend) through `configure` and N shots + downloads on the
loopback fake (`survey.capture.gopro.fake`). Prints, for one shot, every BLE packet written and
received (characteristic, hex) and every HTTP request, then the median time per shot split into shutter
-> acknowledged, acknowledged -> new file known (the fake's encoding time is `--encoding`; a real HERO9's
is unmeasured), and the download. The fake is not a camera: the byte sequence is the documented one,
the times are this computer's protocol overhead plus the fake's encoding.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from survey.capture.gopro.backend import GoProCamera
from survey.capture.gopro.fake import FakeHero9


def run(shots: int = 5, encoding_s: float = 0.5) -> dict:
    out: dict[str, Any] = {"shots": [], "encoding_s": encoding_s}
    with FakeHero9(encoding_s=encoding_s) as fake, tempfile.TemporaryDirectory() as tmp:
        cam = GoProCamera(fake.ble, fake.url, open_timeout_s=10.0)
        t = time.monotonic()
        cam.configure()
        out["open_s"] = time.monotonic() - t
        out["open_wire"] = list(cam.wire)
        for i in range(shots):
            n0 = len(cam.wire)
            t0 = time.monotonic()
            shot = cam.trigger(i)
            t1 = time.monotonic()
            cam.fetch(shot, Path(tmp) / f"{i}.jpg")
            t2 = time.monotonic()
            wire = [
                w for w in cam.wire[n0:] if "5b:01:42" not in w and "02:5b:00" not in w
            ]  # not keep-alives
            out["shots"].append(
                {
                    "file": shot.camera_file,
                    "bytes": shot.size_bytes,
                    "wire": wire,
                    "shutter_to_ack_s": shot.ack_mono_s - shot.trigger_mono_s,
                    "ack_to_file_s": shot.taken_mono_s - shot.ack_mono_s,
                    "trigger_s": t1 - t0,
                    "download_s": t2 - t1,
                    "total_s": t2 - t0,
                }
            )
        out["keep_alives"] = cam.keep_alives
        out["http_refused_while_encoding"] = fake.http_refused_while_encoding
        cam.close()
    s = out["shots"]
    out["median"] = {
        k: statistics.median(x[k] for x in s)
        for k in ("shutter_to_ack_s", "ack_to_file_s", "trigger_s", "download_s", "total_s")
    }
    return out


def to_markdown(r: dict, command: str) -> str:
    lines = [
        f"<!-- written by `{command}`; do not edit -->",
        "",
        f"Against the loopback fake HERO9 (encoding {r['encoding_s']:g} s per photo, a fake's setting), "
        f"{len(r['shots'])} shots. Open (configure): {r['open_s'] * 1000:.0f} ms.",
        "",
        "Wire log of one shot (`->` written by the companion, `<-` notified by the camera; keep-alives "
        "left out):",
        "",
        "```",
    ]
    lines += r["shots"][-1]["wire"]
    lines += ["```", "", "| per shot (median) | ms |", "|---|---|"]
    m = r["median"]
    for k, label in (
        ("shutter_to_ack_s", "BLE shutter written -> `02:01:00` acknowledged"),
        ("ack_to_file_s", "acknowledged -> encoding done, new file in the media list"),
        ("trigger_s", "trigger() total"),
        ("download_s", "download + size check + fsync + rename"),
        ("total_s", "shot + download"),
    ):
        lines.append(f"| {label} | {m[k] * 1000:.1f} |")
    lines += ["", "Once per flight (`configure`), in order:", "", "```"] + r["open_wire"] + ["```"]
    lines += [
        "",
        f"Media-list requests refused while encoding (HERO9: HTTP down): {r['http_refused_while_encoding']}; "
        f"keep-alives sent: {r['keep_alives']}.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.gopro", description=__doc__.split("\n\n")[0])
    p.add_argument("--shots", type=int, default=5)
    p.add_argument(
        "--encoding", type=float, default=0.5, metavar="S", help="the fake's encoding time (0.5 s)"
    )
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", metavar="FILE.md", help="also write the Markdown table here")
    a = p.parse_args(argv)
    r = run(a.shots, a.encoding)
    cmd = (
        "python -m benchmarks.gopro"
        + (f" --shots {a.shots}" if a.shots != 5 else "")
        + (f" --encoding {a.encoding:g}" if a.encoding != 0.5 else "")
        + (f" --out {a.out}" if a.out else "")
    )
    md = to_markdown(r, cmd)
    if a.out:
        Path(a.out).write_text(md)
    print(json.dumps(r, indent=2) if a.json else md, file=sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
