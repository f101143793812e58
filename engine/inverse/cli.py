"""``arthroplan hip forces``: a motion file → per-frame hip contact forces (frames CSV).

    arthroplan hip forces --motion FILE [--grf FILE.mot --grf-setup FILE.xml]
        [--height M --mass KG] [--model FILE.osim] [--side right|left]
        --frames OUT.csv [--json OUT.json]

``--balance leg`` (default) balances the hip, knee and ankle moments of the analysed leg with 38
muscles (as OpenSim's static optimisation does); ``--balance hip`` the hip alone with the 23 hip
units, exactly thesis eq. 3.14. ``--strengths model`` (default) takes the muscles' F_max from
``--model`` when its muscles cover the engine's (Rajagopal or gait2392 names); ``generic`` uses
Rajagopal's, scaled by mass^(2/3). ``--muscle-paths model`` (default) evaluates ``--model``'s own
via-point muscle paths on the motion (gait2392 and its scaled subjects); a model with wrapping
surfaces (Rajagopal), no model or ``fit`` uses the engine's polynomial fit of Rajagopal's paths.
The frames CSV feeds ``arthroplan hip optimise --frames``. Optional exports of the same run:
``--mot OUT.mot`` (joint torques, hip force, reserves, GRFs) and ``--osim OUT.osim`` (the model).
With measured plates under the feet and an uninstrumented chair, seat-off is found from the data
and the chair's reaction estimated before it (``seat.py``); each rise's peak is printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .filtering import DEFAULT_CUTOFF_HZ
from .readers import MotionMappingError
from .settings import choices


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "forces",
        help="hip contact forces from a recorded motion (inverse dynamics + static optimisation)",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("--motion", required=True, help="OpenSim IK .mot/.sto, BVH or C3D file")
    p.add_argument("--grf", help="measured ground reactions (OpenSim external-loads .mot)")
    p.add_argument("--grf-setup", help="ExternalLoads .xml that assigns the --grf columns to bodies")
    p.add_argument("--height", type=float, help="patient height (m), to scale the model")
    p.add_argument("--mass", type=float, help="patient mass (kg), to scale the model")
    p.add_argument("--model", help="OpenSim .osim model (inertial parameters and joint centres)")
    allowed = choices()
    p.add_argument(
        "--side", choices=allowed["side"], default="right", help="hip to analyse (default right)"
    )
    p.add_argument("--cutoff", type=float, default=DEFAULT_CUTOFF_HZ, help="low-pass cut-off, Hz (default 6)")
    p.add_argument(
        "--balance", choices=allowed["balance"], default="leg",
        help="joints the static optimisation balances: leg = hip+knee+ankle (default), hip = eq. 3.14",
    )  # fmt: skip
    p.add_argument(
        "--strengths", choices=allowed["muscle_strengths"], default="model",
        help="muscle F_max: model = from --model's muscles when they map (default), generic = Rajagopal",
    )  # fmt: skip
    p.add_argument(
        "--muscle-paths", choices=allowed["muscle_geometry"], default="model",
        help="muscle geometry: model = --model's via-point paths when it has them (default), fit = Rajagopal fit",
    )  # fmt: skip
    p.add_argument("--frames", required=True, help="output frames CSV (docs/conventions.md)")
    p.add_argument("--json", help="output JSON with every per-frame array")
    p.add_argument("--mot", help="output OpenSim .mot of torques and forces")
    p.add_argument("--osim", help="output the model used as an OpenSim .osim")
    p.set_defaults(func=handle_forces)


def _check(args) -> None:
    from engine.cli import UsageError

    if not Path(args.motion).is_file():
        raise UsageError(f"--motion: no such file {args.motion}")
    if (args.grf is None) != (args.grf_setup is None):
        raise UsageError("--grf and --grf-setup go together")
    for flag, value in (("--grf", args.grf), ("--grf-setup", args.grf_setup), ("--model", args.model)):
        if value is not None and not Path(value).is_file():
            raise UsageError(f"{flag}: no such file {value}")
    if args.model is None and (args.height is None or args.mass is None):
        raise UsageError("give --height and --mass, or --model")
    if args.height is not None and not 1.0 <= args.height <= 2.5:
        raise UsageError(f"--height must be within 1.0-2.5 m, got {args.height}")
    if args.mass is not None and not 20.0 <= args.mass <= 300.0:
        raise UsageError(f"--mass must be within 20-300 kg, got {args.mass}")
    if not 0.5 <= args.cutoff <= 50.0:
        raise UsageError(f"--cutoff must be within 0.5-50 Hz, got {args.cutoff}")


def handle_forces(args: argparse.Namespace) -> int:
    from engine.cli import UsageError

    from .pipeline import hip_forces
    from .settings import HipForcesSettings

    _check(args)
    settings = HipForcesSettings(
        side=args.side, cutoff_hz=args.cutoff, balance=args.balance,
        muscle_strengths=args.strengths, muscle_geometry=args.muscle_paths,
    )  # fmt: skip
    try:
        result = hip_forces(
            args.motion,
            settings,
            grf_mot=args.grf,
            grf_xml=args.grf_setup,
            height_m=None if args.model else args.height,
            mass_kg=None if args.model else args.mass,
            model_osim=args.model,
        )
    except MotionMappingError as exc:
        raise UsageError(str(exc)) from exc
    Path(args.frames).write_text(result.frames_csv_text())
    if args.json:
        Path(args.json).write_text(result.to_json())
    if args.mot:
        Path(args.mot).write_text(result.mot_text())
    if args.osim:
        Path(args.osim).write_text(result.osim_text())
    s = result.summary()
    print(
        f"{s['n_frames']} frames ({result.grf_source} ground reactions): peak hip force "
        f"{s['peak_hip_force_bw']:.2f} BW at {s['peak_time_s']:.3f} s; reserves used on "
        f"{s['frames_with_reserves']} frames (max {s['max_reserve_torque_Nm']:.1f} N·m) -> {args.frames}"
    )
    for t_off, peak, t_peak in result.rise_peaks():
        print(f"seat-off at {t_off:.2f} s: peak hip force {peak:.2f} BW at {t_peak:.2f} s (rising, "
              f"{'measured feet only' if result.grf_source == 'measured' else 'estimated'})")  # fmt: skip
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    return 0
