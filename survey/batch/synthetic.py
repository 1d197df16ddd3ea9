"""A synthetic season for batch counting: canopy photos (`survey.synthetic.canopy`) in
field/flight folders and their manifest, for the tests, `make bench` and docs/scale.md."""

from __future__ import annotations

from pathlib import Path

from survey.batch.manifest import ManifestRow, write_manifest


def write_synthetic_survey(
    folder: str | Path,
    images: int,
    fields: int = 2,
    flights: int = 2,
    size_px: int = 640,
    gsd_mm_px: float = 0.5,
    seed: int = 0,
) -> tuple[Path, list[ManifestRow], list[int]]:
    """(manifest.csv, its rows, the labelled head count of each image): JPEG canopies spread
    round-robin over `fields` x `flights`, image i rendered from seed + i."""
    from survey.synthetic.canopy import CanopySpec, generate_canopy
    from survey.synthetic.dataset import write_image

    root = Path(folder)
    spec = CanopySpec(width_px=size_px, height_px=size_px, gsd_mm_px=gsd_mm_px)
    rows, truth = [], []
    for i in range(images):
        f, g = i % fields, (i // fields) % flights
        flight = f"field{f}-flight{g}"
        rel = f"{flight}/img{i:05d}.jpg"
        syn = generate_canopy(spec, seed + i)
        write_image(root / rel, syn.image_rgb)
        rows.append(ManifestRow(f"field{f}", flight, rel, str((root / rel).resolve()), gsd_mm_px))
        truth.append(syn.count)
    return write_manifest(rows, root / "manifest.csv"), rows, truth
