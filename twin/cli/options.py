"""Options shared by the commands that plan: the part, the scanner, the methods, `--set`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..pipeline.defaults import DEFAULT_METHODS, STAGES

if TYPE_CHECKING:
    from ..model import Plan

# The trajectory step, ms. Below 0.5 ms the samples resolve nothing a robot controller does
# (ABB IRC5 interpolates at 4 ms, the fastest external-control interfaces at 1 ms); above
# 100 ms a transit at joint speed limits moves a joint ~0.5 rad between two collision checks.
DT_MS_RANGE = (0.5, 100.0)
# The twin holds ~1.2 kB per trajectory sample (measured: the default plan at 0.5 ms peaks
# 231 MB against 189 MB at 4 ms, for 36,800 more samples), so this is ~1.2 GB: over an hour of
# cycle time at the default 4 ms.
MAX_TRAJECTORY_SAMPLES = 1_000_000
# The clearance, mm: at most half a metre, the size of the cell's bodies (a margin of 1e300
# overflowed the clearance arithmetic into an internal error, issue 19).
MARGIN_MM_RANGE = (0.0, 500.0)


def add_part_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--part", metavar="NAME|FILE", default=None,
                        help="built-in part name (see 'twin parts') or a mesh/CAD file; "
                             "default: the built-in freeform-500x250")
    parser.add_argument("--unit", choices=("mm", "m"), default="mm",
                        help="length unit of a mesh file (default mm, as CAD exports are)")
    parser.add_argument("--faces", default="up",
                        help="which faces of a file are scanned: 'up' (default: those facing +Z, "
                             "the scanning side; never the bottom of a solid) or 'all'")


def add_scanner_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--scanner", metavar="NAME", default=None,
                       help="scanner from the catalogue (see 'twin plugins'); "
                            "default metrascan-3d-r")
    group.add_argument("--scanner-file", metavar="FILE", default=None,
                       help="a TOML scanner spec (keys of twin.model.ScannerSpec, metres)")


def add_method_options(parser: argparse.ArgumentParser) -> None:
    for stage in STAGES:
        parser.add_argument(f"--{stage}", metavar="NAME", default=None,
                            help=f"{stage} component (default {DEFAULT_METHODS[stage]})")
    parser.add_argument("--set", metavar="STAGE.KEY=VALUE", action="append", default=[],
                        help="a component parameter, e.g. sampler.sections=21 (repeatable)")
    parser.add_argument("--seed", type=seed, default=0,
                        help="random seed, a whole number >= 0 (default 0)")


def seed(text: str) -> int:
    """argparse type: a seed numpy accepts."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"seed must be >= 0, got {value}")
    return value


def parse_sets(items: Sequence[str], stages: Sequence[str] = STAGES) -> dict[str, dict[str, Any]]:
    """['sampler.points=31', ...] -> {'sampler': {'points': '31'}, ...}."""
    params: dict[str, dict[str, Any]] = {s: {} for s in stages}
    for item in items:
        key, sep, value = item.partition("=")
        stage, dot, name = key.partition(".")
        if not sep or not dot or not name or not value:
            raise InputError(f"--set {item!r}: expected STAGE.KEY=VALUE, e.g. sampler.points=31",
                             stage="cli")
        if stage not in params:
            raise InputError(f"--set {item!r}: unknown stage '{stage}' "
                             f"(stages: {', '.join(stages)})", stage="cli")
        params[stage][name] = value
    return params


def add_cell_options(parser: argparse.ArgumentParser) -> None:
    """--robot or --robot-file, and --part-pose: the robot cell a command places the plan in."""
    from ..robot.robots import DEFAULT_ROBOT

    group = parser.add_mutually_exclusive_group()
    group.add_argument("--robot", metavar="NAME", default=None, type=robot_name,
                       help=f"robot model, see 'twin plugins' (default: the --cell file's, else "
                            f"{DEFAULT_ROBOT})")
    group.add_argument("--robot-file", metavar="FILE", dest="robot", type=robot_file,
                       help="a TOML robot (OPW parameters, joint offsets, signs and limits; "
                            "docs/robots.md): registered under its name and used")
    parser.add_argument("--part-pose", metavar="X,Y,Z,ROLL,PITCH,YAW|auto", default=None,
                        type=part_pose,
                        help="the part's seat (centre of the scanned faces' box in X/Y, its "
                             "lowest point in Z, on the table top) in the robot base frame, mm "
                             "and degrees, rotation extrinsic XYZ; 'auto' searches it (twin "
                             "place); default: the --cell file's, else the robot's verified "
                             "placement, turned for the plan's sweep")
    parser.add_argument("--cell", metavar="FILE", default=None, type=cell_file,
                        help="a TOML cell file (docs/cells.md): robot, part pose, obstacles, "
                             "tracker, margin; the command's own options win over it")


def robot_name(name: str) -> str:
    """argparse type of --robot: a registered robot's name (a usage error otherwise)."""
    from ..registry import default_host

    known = default_host().names("robots")
    if name not in known:
        raise argparse.ArgumentTypeError(f"invalid choice: {name!r} (registered robots: "
                                         f"{', '.join(known)}; see 'twin plugins')")
    return name


def robot_file(path: str) -> str:
    """argparse type of --robot-file: the robot read from the file, registered in this process'
    plugin host; -> its name. A bad file is a usage error (exit 2) naming the file and key."""
    from ..errors import InputError, PluginError
    from ..robot.robots import register_robot_file

    try:
        robot = register_robot_file(path)
    except (InputError, PluginError) as exc:
        raise argparse.ArgumentTypeError(exc.message) from None
    return robot.name


def cell_file(path: str):  # -> twin.robot.cell_file.CellSpec
    """argparse type of --cell: the cell file read and checked (every problem at once)."""
    from ..robot.cell_file import read_cell

    try:
        return read_cell(path)
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None


def robot_of(args: argparse.Namespace) -> str:
    """The robot a command flies: --robot, else the --cell file's, else the default."""
    from ..robot.robots import DEFAULT_ROBOT

    cell = getattr(args, "cell", None)
    return args.robot or (cell.robot if cell is not None else None) or DEFAULT_ROBOT


def margin_mm_of(args: argparse.Namespace) -> float:
    """--margin-mm, else the --cell file's, else 5 mm; checked."""
    from ..place.auto import cell_margin_mm

    value = args.margin_mm
    if value is None:
        value = cell_margin_mm(getattr(args, "cell", None))
    check_margin_mm(value)
    return value


def part_pose(text: str) -> str:
    """argparse type: 'auto' or a pose twin.robot.cell.parse_pose takes, checked before work."""
    from ..robot.cell import parse_pose

    if text.strip().lower() == "auto":
        return "auto"
    try:
        parse_pose(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(exc.message) from None
    return text


def check_dt_ms(dt_ms: float) -> float:
    """--dt-ms in DT_MS_RANGE -> the step in seconds."""
    lo, hi = DT_MS_RANGE
    if not lo <= dt_ms <= hi:
        raise InputError(f"--dt-ms must lie in {lo:g}..{hi:g} ms (a controller's interpolation "
                         f"period; default 4), got {dt_ms:g}", stage="cli")
    return dt_ms * 1e-3


def check_trajectory_size(plan: Plan, dt: float, remedy: str) -> None:
    """Refuse a plan whose strokes alone, at their scan speeds, take more samples of `dt` s than
    the twin can hold (transits only add to that). `remedy` says what the user can change."""
    from ..robot.motion import strokes_time

    scan_s = strokes_time(plan)
    samples = scan_s / dt
    if samples > MAX_TRAJECTORY_SAMPLES:
        raise InputError(f"the plan's strokes take {scan_s:.6g} s at their scan speeds, "
                         f"{samples:.3g} samples of {dt * 1e3:g} ms, more than the "
                         f"{MAX_TRAJECTORY_SAMPLES:,} the twin holds in memory; {remedy}",
                         stage="cli")


def _file_in_the_way(folder: Path) -> Path | None:
    """The nearest existing one of `folder` and its parents, when it is not a folder."""
    for candidate in (folder, *folder.parents):
        if candidate.exists():
            return None if candidate.is_dir() else candidate
    return None


def _named(path: str) -> Path:
    if not path.strip():  # Path("") is ".": the outputs would land in the current folder
        raise InputError("--out is empty; name the output", stage="cli")
    return Path(path)


def check_out_dir(path: str) -> Path:
    """--out DIR, refused before any work when it is empty, when a file stands where a folder
    must be, or when nothing can be written there (read-only, no permission, disk full)."""
    from ..fileio import check_writable

    out = _named(path)
    blocker = _file_in_the_way(out)
    if blocker is not None:
        raise InputError(f"--out {path}: {blocker} is a file, not a folder; name a folder",
                         stage="cli")
    check_writable(out, f"--out {path}")
    return out


def check_out_file(path: str) -> Path:
    """--out FILE, refused before any work when it is empty, a folder, anything but a regular
    file (a device, a FIFO: the output replaces what it names), when its folder cannot be made
    or nothing can be written there."""
    from ..fileio import check_output_target, check_writable

    out = _named(path)
    if out.is_dir():
        raise InputError(f"--out {path} is a folder; name the file to write", stage="cli")
    blocker = _file_in_the_way(out.parent)
    if blocker is not None:
        raise InputError(f"--out {path}: {blocker} is a file, not a folder", stage="cli")
    check_output_target(out)
    check_writable(out.parent, f"--out {path}")
    return out


def check_margin_mm(margin_mm: float) -> float:
    """--margin-mm in MARGIN_MM_RANGE -> the clearance in metres."""
    lo, hi = MARGIN_MM_RANGE
    if not lo <= margin_mm <= hi:
        raise InputError(f"--margin-mm must lie in {lo:g}..{hi:g} mm (the clearance every pair "
                         f"of bodies keeps; default 5), got {margin_mm:g}", stage="cli")
    return margin_mm * 1e-3


def add_limit_options(parser: argparse.ArgumentParser) -> None:
    """--max-part-mb and --max-faces: the part file sizes a command reads (twin.parts.load)."""
    from ..parts.load import PartLimits

    parser.add_argument("--max-part-mb", metavar="MB", type=float,
                        default=PartLimits.max_bytes / 2**20,
                        help="largest part file read, MiB (default %(default)g)")
    parser.add_argument("--max-faces", metavar="N", type=int, default=PartLimits.max_faces,
                        help="most triangles a mesh part may have (default %(default)d)")


def apply_limit_options(args: argparse.Namespace) -> None:
    """Set the limits of `add_limit_options` for the rest of the command."""
    from ..parts.load import PartLimits, set_part_limits

    if not (args.max_part_mb > 0 and args.max_faces > 0):
        raise InputError(f"--max-part-mb and --max-faces must be > 0, got {args.max_part_mb:g} "
                         f"and {args.max_faces}", stage="cli")
    set_part_limits(PartLimits(max_bytes=int(args.max_part_mb * 2**20),
                               max_faces=args.max_faces))
