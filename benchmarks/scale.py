"""`python -m benchmarks.scale` (part of `make bench`): what the scale-out engines cost here.

Each measurement runs in a fresh child process (so one engine's start-up, imports and memory
high-water mark never count against the other) while this process samples the child's whole
process tree (for Ray: the driver, GCS, raylet and every worker) for its peak PSS (proportional
set size: shared pages split between the processes that map them, so torch mapped by three
workers is not counted three times):

* sweep: flights per minute of `flightcore.sweep` on the serial engine and on a local Ray
  cluster of --cpus, the same flights (spiral cylinder, mass/wind/gust varied), and whether the
  two results tables are byte-identical;
* counting: images per second of `survey.batch` over --images synthetic 640-px canopies
  (rendered once into .cache/), untrained yolov8n weights (saved once; threshold 2e-5, so its
  ~1e-4 scores still give boxes to count), serial with torch on --cpus threads vs a Ray Data
  actor pool of --cpus one-thread actors, and whether every image's and tile's count agrees;
* ray: start and stop time of an empty local cluster and its idle PSS.

Wall times include each engine's start-up (that is what a user waits for). The machine is
shared: ratios from one run mean more than absolute numbers. ``--doc docs/scale.md`` rewrites
the measured section of that page (``--from-json FILE``: from a result it saved, without
measuring again). ``--quick``: small sizes, a smoke run.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- measured:start -->", "<!-- measured:end -->"
SWEEP_VARY = "mass=0.5:1.2,wind=0:6,wind_from=0:360,gust=0:2"
YOLO_CONF = 2e-5


# ---------------------------------------------------------------------- child workloads


def _child_sweep(engine: str, cpus: int, runs: int, duration_s: float, out: str) -> dict:
    from flightcore.sweep import SweepConfig, parse_vary, run_sweep

    config = SweepConfig(
        "spiral-cylinder", ("stsmc", "pid"), runs, parse_vary(SWEEP_VARY), seed=1, duration_s=duration_s
    )
    res = run_sweep(config, out, engine, cpus=cpus, progress=False)
    digest = hashlib.sha256((Path(out) / "results.csv").read_bytes()).hexdigest()
    return {
        "flights": res.flown,
        "wall_s": res.wall_s,
        "flights_per_min": res.flights_per_min,
        "workers": res.workers,
        "digest": digest,
    }


def _child_count(engine: str, cpus: int, manifest: str, weights: str, db: str) -> dict:
    from survey.batch.manifest import read_manifest
    from survey.batch.pipeline import DetectorConfig, count_batch
    from survey.batch.store import BatchStore

    rows = read_manifest(manifest)
    threads = cpus if engine == "serial" else 1
    config = DetectorConfig("yolo", weights, conf=YOLO_CONF, threads=threads)
    with BatchStore(db) as store:
        rep = count_batch(
            rows,
            store,
            config,
            engine,
            cpus=cpus,
            workers=None if engine == "serial" else cpus,
            batch_size=8,
            progress=False,
        )
        images = [(i["flight"], i["image"], i["heads"]) for i in store.images()]
        tiles = [(t["flight"], t["image"], t["tile"], t["heads"]) for t in store.tiles()]
    digest = hashlib.sha256(json.dumps([images, tiles]).encode()).hexdigest()
    return {
        "images": rep.counted + rep.failed,
        "failed": rep.failed,
        "heads": rep.heads,
        "wall_s": rep.wall_s,
        "images_per_s": rep.images_per_s,
        "workers": rep.workers,
        "threads": threads,
        "digest": digest,
    }


def _child_ray_idle(cpus: int) -> dict:
    from flightcore.engine import ray_session

    t0 = time.perf_counter()
    with ray_session(num_cpus=cpus) as ray:
        started = time.perf_counter() - t0
        ray.get(ray.remote(lambda: 1).remote())  # one worker up
        time.sleep(3.0)  # idle: the parent samples memory meanwhile
        t1 = time.perf_counter()
    return {"start_s": started, "stop_s": time.perf_counter() - t1}


CHILDREN: dict[str, Callable[..., dict[str, Any]]] = {
    "sweep": _child_sweep,
    "count": _child_count,
    "ray_idle": _child_ray_idle,
}


# ---------------------------------------------------------------------- measuring


def _tree_pss_bytes(pid: int) -> int:
    import psutil

    try:
        root = psutil.Process(pid)
        procs = [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return 0
    total = 0
    for p in procs:
        try:
            total += p.memory_full_info().pss
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return total


def measure(kind: str, **kwargs: Any) -> dict:
    """Run CHILDREN[kind](**kwargs) in a fresh process; its JSON result plus peak tree PSS."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]),
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "benchmarks.scale", "--child", kind, json.dumps(kwargs)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    peak = [0]
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            peak[0] = max(peak[0], _tree_pss_bytes(proc.pid))
            stop.wait(0.25)

    t = threading.Thread(target=sample, daemon=True)
    t.start()
    out, err = proc.communicate()
    stop.set()
    t.join()
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark child {kind} failed ({proc.returncode}): {err[-2000:]}")
    result = json.loads(out.strip().splitlines()[-1])
    result["peak_pss_mib"] = peak[0] / 2**20
    return result


def _work_dir(name: str) -> Path:
    from survey.counting.offline import project_cache_dir

    d = project_cache_dir() / "bench-scale" / name
    d.mkdir(parents=True, exist_ok=True)
    return d


def sweep_rows(cpus: int, runs: int, duration_s: float) -> list[dict]:
    import shutil

    rows = []
    for engine in ("serial", "ray"):
        out = _work_dir(f"sweep-{engine}")
        shutil.rmtree(out)
        r = measure("sweep", engine=engine, cpus=cpus, runs=runs, duration_s=duration_s, out=str(out))
        rows.append(
            {
                "engine": engine,
                "workers": r["workers"],
                "flights": r["flights"],
                "flight_s": duration_s,
                "wall_s": r["wall_s"],
                "flights_per_min": r["flights_per_min"],
                "peak_pss_mib": r["peak_pss_mib"],
                "digest": r["digest"][:12],
            }
        )
    same = rows[0]["digest"] == rows[1]["digest"]
    for r in rows:
        r["rows_identical"] = same
        r["speedup"] = r["flights_per_min"] / rows[0]["flights_per_min"]
    return rows


def _season(images: int) -> tuple[Path, Path]:
    """The cached synthetic season (manifest) and untrained weights; a larger cached season is
    cut to its first `images` photos rather than rendered again."""
    d = _work_dir(f"season-{images}")
    manifest = d / "manifest.csv"
    larger = sorted(
        (p for p in d.parent.glob("season-*/manifest.csv") if int(p.parent.name.split("-")[1]) > images),
        key=lambda p: int(p.parent.name.split("-")[1]),
    )
    if not manifest.exists() and larger:
        from dataclasses import replace

        from survey.batch.manifest import read_manifest, write_manifest

        write_manifest([replace(r, image=r.path) for r in read_manifest(larger[0])[:images]], manifest)
    if not manifest.exists():
        from survey.batch.synthetic import write_synthetic_survey

        print(f"  rendering {images} synthetic photos into {d} (once) ...", file=sys.stderr, flush=True)
        tmp, _, _ = write_synthetic_survey(d, images, fields=4, flights=5, size_px=640)
        assert tmp == manifest
    weights = _work_dir("weights") / "yolov8n-untrained.pt"
    if not weights.exists():
        from survey.counting.yolo import load_yolo

        load_yolo("yolov8n.yaml").save(str(weights))
    return manifest, weights


def counting_rows(cpus: int, images: int) -> list[dict]:
    manifest, weights = _season(images)
    rows = []
    for engine in ("serial", "ray"):
        db = _work_dir(f"count-{engine}") / "counts.sqlite"
        for p in db.parent.glob("counts.sqlite*"):
            p.unlink()
        r = measure(
            "count", engine=engine, cpus=cpus, manifest=str(manifest), weights=str(weights), db=str(db)
        )
        rows.append(
            {
                "engine": engine,
                "workers": r["workers"],
                "threads": r["threads"],
                "images": r["images"],
                "heads": r["heads"],
                "wall_s": r["wall_s"],
                "images_per_s": r["images_per_s"],
                "peak_pss_mib": r["peak_pss_mib"],
                "digest": r["digest"][:12],
            }
        )
    same = rows[0]["digest"] == rows[1]["digest"]
    for r in rows:
        r["counts_identical"] = same
        r["speedup"] = r["images_per_s"] / rows[0]["images_per_s"]
    return rows


def ray_idle_rows(cpus: int) -> list[dict]:
    r = measure("ray_idle", cpus=cpus)
    return [
        {
            "cluster": f"local, {cpus} CPUs",
            "start_s": r["start_s"],
            "stop_s": r["stop_s"],
            "peak_pss_mib": r["peak_pss_mib"],
        }
    ]


# ---------------------------------------------------------------------- output


def _table(rows: list[dict]) -> str:
    from tabulate import tabulate

    def fmt(v: Any) -> Any:
        if isinstance(v, bool):
            return "yes" if v else "NO"
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
        return v

    headers = list(dict.fromkeys(k for r in rows for k in r))
    return tabulate([[fmt(r.get(h, "")) for h in headers] for r in rows], headers=headers, tablefmt="github")


def render(result: dict) -> str:
    lines = [
        f"Measured by `python -m benchmarks.scale{result['args']}` (part of `make bench`) "
        f"on {result['cpu_count']} CPUs, load average {result['load_average_1min']:.1f} at the start"
        + (
            f" and {result['load_average_1min_end']:.1f} at the end"
            if "load_average_1min_end" in result
            else ""
        )
        + f", Python {result['python']}, ray {result['ray_version']}; "
        "wall times include each engine's start-up.",
        "",
    ]
    if "sweep" in result:
        lines += [
            "**Sweep** (spiral cylinder, stsmc and pid, mass/wind/gust varied):",
            "",
            _table(result["sweep"]),
            "",
        ]
    if "counting" in result:
        lines += [
            "**Batch counting** (synthetic 640-px canopies, untrained yolov8n, one 640-px tile each):",
            "",
            _table(result["counting"]),
            "",
        ]
    if "ray" in result and isinstance(result["ray"], list):
        lines += ["**An empty local Ray cluster:**", "", _table(result["ray"]), ""]
    return "\n".join(lines)


def splice(doc: Path, text: str) -> None:
    old = doc.read_text()
    if START not in old or END not in old:
        raise SystemExit(f"{doc}: no {START} ... {END} markers")
    head, rest = old.split(START, 1)
    doc.write_text(head + START + "\n" + text + "\n" + END + rest.split(END, 1)[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.scale", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes: a smoke run")
    ap.add_argument("--cpus", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--runs", type=int, help="sweep runs (x 2 controllers); default 30")
    ap.add_argument("--images", type=int, help="photos to count; default 200")
    ap.add_argument("--only", choices=("sweep", "counting", "ray"))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--doc", type=Path, help="rewrite the measured section of this page")
    ap.add_argument(
        "--from-json",
        type=Path,
        metavar="FILE",
        help="render (and with --doc splice) a result this command saved (--json output or "
        ".cache/bench-scale/results/last.json) instead of measuring",
    )
    ap.add_argument("--child", nargs=2, metavar=("KIND", "JSON"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(CHILDREN[args.child[0]](**json.loads(args.child[1]))))
        return 0
    if args.from_json:
        try:
            saved = json.loads(args.from_json.read_text())
            text = render(saved)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SystemExit(
                f"--from-json {args.from_json}: not a saved benchmarks.scale result ({exc})"
            ) from None
        print(text)
        if args.doc:
            splice(args.doc, text)
        return 0
    try:
        import ray
    except ImportError:
        print("benchmarks.scale: ray is not installed (pip install -e '.[scale]'); skipped", file=sys.stderr)
        return 0
    runs = args.runs or (3 if args.quick else 30)
    images = args.images or (16 if args.quick else 200)
    shown = " ".join(a for a in (argv if argv is not None else sys.argv[1:]) if a != "--json")
    result: dict[str, Any] = {
        "args": f" {shown}" if shown else "",
        "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "python": sys.version.split()[0],
        "ray_version": ray.__version__,
    }

    def say(m: str) -> None:
        print(m, file=sys.stderr, flush=True)

    if args.only in (None, "ray"):
        say("scale: empty Ray cluster ...")
        result["ray"] = ray_idle_rows(args.cpus)
    if args.only in (None, "sweep"):
        flight_s = 2.0 if args.quick else 10.0
        say(f"scale: sweep, {2 * runs} flights of {flight_s:g} s, serial vs Ray ...")
        result["sweep"] = sweep_rows(args.cpus, runs, flight_s)
    if args.only in (None, "counting"):
        say(f"scale: batch counting, {images} photos, serial vs Ray ...")
        result["counting"] = counting_rows(args.cpus, images)
    result["load_average_1min_end"] = os.getloadavg()[0]
    (_work_dir("results") / "last.json").write_text(json.dumps(result, indent=1))
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print(render(result))
    if args.doc:
        splice(args.doc, render(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
