"""``vo-check-dataset``: check a KITTI odometry or TUM RGB-D folder, summarise each sequence.

    vo-check-dataset kitti /data/kitti/odometry/dataset [--camera image_0]
    vo-check-dataset tum /data/tum [--max-difference 0.02] [--offset 0]

(``python -m vo.data.check`` and ``python tools/check_dataset.py`` are the same command.)

Every sequence is read with the loaders training uses, and every image is decoded (with
--no-decode only each file's header is read, as training's set-up check does: size,
channels, truncation). The first problem ends the check with exit status 2 and a message
naming the file, the line or value, and what was expected. Each sequence is logged as it
is done (with its frame count), since decoding a whole KITTI sequence takes a while.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from vo.data.headers import check_frames
from vo.data.images import load_frame
from vo.data.kitti import CAMERAS, KittiSource
from vo.data.sequence import ImageSequence
from vo.data.tum import TumSource
from vo.errors import VOError, report_error

log = logging.getLogger(__name__)


def _decode_all(sequence: ImageSequence, decode: bool) -> None:
    if not decode:
        check_frames([sequence], sequence.name, progress=False)
        return
    height, width = sequence.image_size
    for frame in sequence.frames:
        load_frame(frame, sequence.grey, sequence.image_size, height, width)


def _row(sequence: ImageSequence, camera: str, listed: int, note: str) -> list[str]:
    height, width = sequence.image_size
    duration = float(sequence.stamps[-1] - sequence.stamps[0])
    poses = "-" if sequence.poses is None else str(len(sequence.poses))
    return [
        sequence.name,
        camera,
        str(listed),
        poses,
        str(sequence.dropped),
        f"{width}x{height}",
        "grey" if sequence.grey else "rgb",
        f"{duration:.1f} s",
        note,
    ]


def _progress(rows: list[list[str]], done: int, total: int) -> None:
    name, camera, frames = rows[-1][:3]
    log.info("sequence %s (%d/%d) %s: %s frames checked", name, done, total, camera, frames)


def check(kind: str, root: Path, args: argparse.Namespace) -> list[list[str]]:
    """Read every sequence under ``root``; return summary rows (raises `VOError`)."""
    rows: list[list[str]] = []
    if kind == "kitti":
        base = KittiSource(root, "image_0")
        names = base.sequence_names()
        for name in names:
            cameras = [args.camera] if args.camera else CAMERAS
            present = [c for c in cameras if (root / "sequences" / name / c).is_dir()]
            if not present:
                raise VOError(f"{root / 'sequences' / name}: no camera folder {list(cameras)}")
            for camera in present:
                seq = KittiSource(root, camera).load(name, require_poses=False)
                _decode_all(seq, not args.no_decode)
                times = (root / "sequences" / name / "times.txt").is_file()
                note = "" if times else "no times.txt: 10 Hz assumed"
                if seq.poses is None:
                    note = "; ".join(filter(None, [note, "no poses: inference only"]))
                rows.append(_row(seq, camera, len(seq), note))
                _progress(rows, names.index(name) + 1, len(names))
    else:
        source = TumSource(root, args.camera or "auto", None, args.offset, args.max_difference)
        names = source.sequence_names()
        for name in names:
            seq = source.load(name, require_poses=False)
            _decode_all(seq, not args.no_decode)
            note = "no groundtruth.txt: inference only" if seq.poses is None else ""
            rows.append(_row(seq, "rgb", len(seq) + seq.dropped, note))
            _progress(rows, names.index(name) + 1, len(names))
    if not rows:
        raise VOError(f"{root}: no sequences found")
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the check; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("kind", choices=("kitti", "tum"), help="dataset layout")
    parser.add_argument("root", type=Path, help="dataset folder")
    parser.add_argument("--camera", help="KITTI: only this camera folder; TUM: freiburg1|2|3")
    parser.add_argument("--offset", type=float, default=0.0, help="TUM: seconds added to gt")
    parser.add_argument(
        "--max-difference", type=float, default=0.02, help="TUM: association bound, seconds"
    )
    parser.add_argument(
        "--no-decode", action="store_true", help="read each image's header only (fast)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(format="%(message)s", level=logging.INFO)
    try:
        rows = check(args.kind, args.root, args)
    except VOError as err:
        return report_error(err)
    header = ["sequence", "camera", "frames", "poses", "dropped", "size", "type", "duration", ""]
    assoc = "associated" if args.kind == "tum" else "poses"
    header[3] = assoc
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for row in [header, *rows]:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)).rstrip())
    print(f"ok: {args.kind} {args.root}: {len({r[0] for r in rows})} sequences")
    return 0


if __name__ == "__main__":
    sys.exit(main())
