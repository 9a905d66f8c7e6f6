"""The ``ipe-gym`` command: wires the library's pieces together, adds nothing of its own."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

# headless machines render through EGL; this must be decided before MuJoCo is imported
if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")


def _demo(args: argparse.Namespace) -> int:
    from ipe_gym.demo import run_demo

    paths = run_demo(Path(args.out), duration=args.duration, seed=args.seed)
    for name, path in paths.items():
        print(f"wrote {name}: {path}")
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from ipe_gym.calibration import DEFAULT_RATIOS, SURFACES, calibrate, format_table

    ratios = [float(r) for r in args.ratios.split(",")] if args.ratios else DEFAULT_RATIOS
    config = {"vehicle": args.vehicle} if args.vehicle else None
    for surface in SURFACES if args.surface == "all" else [args.surface]:
        print(format_table(calibrate(surface, ratios, config=config)))
        print()
    return 0


def _render(args: argparse.Namespace) -> int:
    import ipe_gym  # noqa: F401
    from ipe_gym.demo import render_frame

    render_frame(args.env, Path(args.out), camera=args.camera, width=args.width, height=args.height)
    print(f"wrote {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ipe-gym", description="Quadrotors that feel ground, ceiling and wall.")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="fly IPECeiling-v0 along a sinusoid; plot command vs distance; render a frame")
    demo.add_argument("--out", default="outputs/demo", help="output folder (default: outputs/demo)")
    demo.add_argument("--duration", type=float, default=60.0, help="simulated seconds (default: 60)")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=_demo)
    cal = sub.add_parser("calibrate", help="print the hover command vs d/R table of the IPE calibration")
    cal.add_argument("--surface", choices=["ground", "ceiling", "wall", "all"], default="all")
    cal.add_argument("--ratios", default="", help="comma-separated d/R values (default: 1.2,1.5,2,3,4,6,8)")
    cal.add_argument("--vehicle", default="", help="vehicle name (default: the scene's, cf134)")
    cal.set_defaults(func=_calibrate)
    ren = sub.add_parser("render", help="render one frame of an env to PNG")
    ren.add_argument("--env", default="IPECourse-v0")
    ren.add_argument("--out", default="outputs/frame.png")
    ren.add_argument("--camera", default="overview")
    ren.add_argument("--width", type=int, default=800)
    ren.add_argument("--height", type=int, default=600)
    ren.set_defaults(func=_render)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"ipe-gym: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
