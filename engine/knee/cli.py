"""``arthroplan knee evaluate | sensitivity | optimise``: the knee engine on the command line.

    arthroplan knee evaluate --height 1.68 --mass 66.7 --age 88 --placement femoral.anterior=1 --json out.json
    arthroplan knee sensitivity --loads loads.json --json sens.json
    arthroplan knee optimise --preset 4 --json opt.json
    arthroplan knee fit-implant --femoral F.stl --tibial T.stl --patellar P.stl [--frames dm-mesh|body]
    arthroplan knee validate-gait --json gait.json [--ligaments dm|thesis|jw_calibrated] [--calibrate-on og1,og2,og3]

Loads: a co-simulated sit-to-stand for --height/--mass/--age/--condition (``cosimulation``), or a
serialised ``KneeLoads`` (--loads FILE.json). JSON shapes: ``engine/knee/README.md``.
Exit status 0 when everything converged, 1 when a solve did not (the JSON says so), 2 for invalid
input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from engine.cli import UsageError

from .constants import DEFAULT_LIGAMENT_SET, LIGAMENT_SETS
from .placement import parse_placement

LIGAMENT_SETS_HELP = ("jw_calibrated: DM.osim's strands with slack lengths calibrated on measured gait forces "
                      "(eq. 5.10 on the Knee Grand Challenge patient's og1-og3); dm: DM.osim's 149 strands; "
                      "thesis: Table 5.1's 20 bundles")


def _common(p: argparse.ArgumentParser) -> None:
    from engine.predictive.cli import CLI_CONDITIONS

    source = p.add_argument_group("loads: a co-simulated sit-to-stand (default) or a KneeLoads file")
    source.add_argument("--loads", type=Path, default=None, metavar="LOADS.json", help="serialised KneeLoads")
    source.add_argument("--height", type=float, default=None, metavar="M", help="body height, m")
    source.add_argument("--mass", type=float, default=None, metavar="KG", help="body mass, kg")
    source.add_argument("--age", type=float, default=None, metavar="Y", help="age, years (strength 0.85/decade after 50)")
    source.add_argument("--condition", default="healthy", help="|".join(CLI_CONDITIONS))
    p.add_argument("--implant", type=Path, default=None, metavar="DIR|FILE.json",
                   help="a fitted implant JSON, or a folder with femoral/tibial/patellar STL files "
                        "(metres, in DM's body frames); default: the DM implant")
    p.add_argument("--ligaments", choices=LIGAMENT_SETS, default=DEFAULT_LIGAMENT_SET,
                   help=f"{LIGAMENT_SETS_HELP} (default {DEFAULT_LIGAMENT_SET})")
    p.add_argument("--placement", default="", metavar="COMPONENT.DOF=VALUE,...",
                   help="e.g. femoral.anterior=1,tibial.abduction=-2 (mm, deg; signs of Fig. 5.14)")
    p.add_argument("--json", required=True, type=Path, metavar="OUT.json")


def register(subparsers) -> None:
    evaluate = subparsers.add_parser("evaluate", help="12-DoF knee over a sit-to-stand, indices and band means")
    _common(evaluate)
    evaluate.set_defaults(func=_run_evaluate)
    sensitivity = subparsers.add_parser("sensitivity", help="±1 mm / ±3° effects of the 12 placement DoFs")
    _common(sensitivity)
    sensitivity.set_defaults(func=_run_sensitivity)
    optimise = subparsers.add_parser("optimise", help="optimal placement, thesis eq. 5.16")
    _common(optimise)
    weights = optimise.add_mutually_exclusive_group(required=True)
    weights.add_argument("--weights", type=float, nargs=3, metavar=("W_LD", "W_LB", "W_VV"))
    weights.add_argument("--preset", type=int, choices=(1, 2, 3, 4), help="Table 5.3's weightings")
    optimise.add_argument("--targets", type=float, nargs=3, default=(0.0, 0.0, 0.0), metavar=("I_LD", "I_LB", "ALPHA"))
    optimise.add_argument("--bounds-mm", type=float, default=2.0, metavar="MM")
    optimise.add_argument("--bounds-deg", type=float, default=3.0, metavar="DEG")
    optimise.add_argument("--max-iterations", type=int, default=30, metavar="N")
    optimise.set_defaults(func=_run_optimise)
    fit = subparsers.add_parser("fit-implant", help="the seven contact spheres (Fig. 5.3) of three STL files, "
                                                    "JSON on stdout")
    for component in ("femoral", "tibial", "patellar"):
        fit.add_argument(f"--{component}", required=True, type=Path, metavar="FILE.stl",
                         help=f"the {component} component's articular surface, metres")
    fit.add_argument("--frames", choices=("dm-mesh", "body"), default="dm-mesh",
                     help="dm-mesh (default): each file in the frame of DM's contact mesh it replaces, placed "
                          "in its bone as DM.osim places that mesh; body: already in DM's body frames")
    fit.add_argument("--source", default=None, help="the implant's label in the JSON")
    fit.set_defaults(func=_run_fit_implant)
    gait = subparsers.add_parser("validate-gait", help="predict JW's measured medial/lateral knee forces in his six "
                                                       "gait cycles (Knee Grand Challenge), eq. 5.10 calibration")
    # dm, not the product default: jw_calibrated is what calibrating dm here produced
    gait.add_argument("--ligaments", choices=LIGAMENT_SETS, default="dm",
                      help=f"{LIGAMENT_SETS_HELP} (default dm: the set --calibrate-on calibrates)")
    gait.add_argument("--calibrate-on", default="og1,og2,og3", metavar="CYCLES",
                      help="comma-separated cycles for eq. 5.10 (default og1,og2,og3); 'none': no calibration")
    gait.add_argument("--cycles", default="og1,og2,og3,og4,og5,og7", metavar="CYCLES",
                      help="the cycles to predict (default all six)")
    gait.add_argument("--max-calibration-iterations", type=int, default=20, metavar="N")
    gait.add_argument("--plot", type=Path, default=None, metavar="FILE.png",
                      help="also plot predicted against measured forces (PNG)")
    gait.add_argument("--write-ligaments", type=Path, default=None, metavar="FILE.json",
                      help="write the calibrated slack factors as a ligament-set file (gait_validation."
                           "load_calibrated_ligaments)")
    gait.add_argument("--json", required=True, type=Path, metavar="OUT.json")
    gait.set_defaults(func=_run_validate_gait)


def _implant(path: Path | None):
    from .implant import default_implant, fit_implant, load_implant

    if path is None:
        return default_implant()
    try:
        if path.is_file():
            return load_implant(path)
        if path.is_dir():
            stls = {p.name.lower(): p for p in path.glob("*") if p.suffix.lower() == ".stl"}

            def pick(*keys):
                found = [p for name, p in stls.items() if any(k in name for k in keys)]
                if len(found) != 1:
                    raise UsageError(f"--implant {path}: expected one STL file named like {'/'.join(keys)}")
                return found[0]

            return fit_implant(pick("femoral", "femur"), pick("tibial", "tibia"), pick("patella"))
    except (ValueError, KeyError, json.JSONDecodeError) as exc:
        raise UsageError(f"--implant {path}: {exc}") from exc
    raise UsageError(f"--implant {path}: no such file or folder")


def _case(args: argparse.Namespace):
    """(KneeCase, co-simulation record {"iterations", "status"} or None, placement)."""
    from .dm_model import load_dm_model
    from .evaluate import KneeCase
    from .ligaments import load_ligaments
    from .loads import KneeLoads

    try:
        placement = parse_placement(args.placement)
    except ValueError as exc:
        raise UsageError(f"--placement: {exc}") from exc
    dm = load_dm_model()
    implant = _implant(args.implant)
    ligaments = load_ligaments(args.ligaments, dm=dm)
    if args.loads is not None:
        if any(v is not None for v in (args.height, args.mass, args.age)):
            raise UsageError("--loads excludes --height/--mass/--age")
        try:
            loads = KneeLoads.from_json(args.loads)
        except (OSError, ValueError, KeyError) as exc:
            raise UsageError(f"--loads {args.loads}: {exc}") from exc
        return KneeCase(loads, implant, ligaments, dm), None, placement
    loads, iterations = _co_simulated_loads(args, dm, implant, ligaments, placement)
    return KneeCase(loads, implant, ligaments, dm), iterations, placement


def _co_simulated_loads(args, dm, implant, ligaments, placement):
    from engine.predictive.cli import body_from_args, condition_from_arg

    from .cosimulation import co_simulate, recosimulator

    condition = condition_from_arg(args.condition)
    body = body_from_args(args.height, args.mass)
    if args.age is not None and not 18 <= args.age <= 110:
        raise UsageError(f"--age {args.age}: must be within 18-110")
    result = co_simulate(body, condition, age_years=args.age, implant=implant, ligaments=ligaments,
                         placement=placement, dm=dm)
    if not result.converged:
        print(f"arthroplan: co-simulation {result.status}", file=sys.stderr)
    if result.loads is None:  # nothing to evaluate (e.g. the prediction failed)
        args.json.write_text(json.dumps({"converged": False, "co_simulation_status": result.status}))
        raise SystemExit(1)
    initial = None if result.frames is None else result.frames.unknowns  # the last pass's 12-DoF solution
    recosimulate = None if result.sek is None else recosimulator(result, body, condition, age_years=args.age,
                                                                 implant=implant, ligaments=ligaments, dm=dm)
    return result.loads, {"iterations": result.iterations, "status": result.status, "initial": initial,
                          "recosimulate": recosimulate}


def _write(args, payload: dict, converged: bool, co_simulation: dict | None) -> int:
    payload["co_simulation_iterations"] = None if co_simulation is None else co_simulation["iterations"]
    payload["co_simulation_status"] = None if co_simulation is None else co_simulation["status"]
    if co_simulation is not None and co_simulation["status"] != "converged":
        converged = False
        payload["converged"] = False
    args.json.write_text(json.dumps(payload, indent=1))
    if not converged:
        print("arthroplan: some 12-DoF frames or the optimisation did not converge (see the JSON)", file=sys.stderr)
        return 1
    return 0


def _run_evaluate(args: argparse.Namespace) -> int:
    from .evaluate import evaluate_case

    case, co_simulation, placement = _case(args)
    evaluation = evaluate_case(case, placement, initial=None if co_simulation is None else co_simulation["initial"])
    payload = evaluation.to_json()
    print(f"knee evaluate: {case.loads.n_frames} frames, {int(evaluation.frames.converged.sum())} converged, "
          f"{evaluation.solve_time_s:.2f} s")
    return _write(args, payload, evaluation.converged, co_simulation)


def _run_sensitivity(args: argparse.Namespace) -> int:
    from .evaluate import evaluate_case
    from .sensitivity import sensitivity

    case, co_simulation, placement = _case(args)
    baseline = None
    if co_simulation is not None:
        baseline = evaluate_case(case, placement, initial=co_simulation["initial"])
    result = sensitivity(case, placement, baseline=baseline)
    payload = result.to_json()
    print(f"knee sensitivity: 24 perturbations + baseline, {result.solve_time_s:.2f} s")
    return _write(args, payload, result.converged, co_simulation)


def _run_optimise(args: argparse.Namespace) -> int:
    from .optimise import PRESETS, optimise, optimise_recosimulated

    if args.bounds_mm < 0 or args.bounds_deg < 0:
        raise UsageError("--bounds-mm/--bounds-deg must be >= 0")
    if args.max_iterations < 1:
        raise UsageError("--max-iterations must be >= 1")
    weights = PRESETS[args.preset] if args.preset is not None else tuple(args.weights)
    if min(weights) < 0:
        raise UsageError("--weights must be >= 0")
    case, co_simulation, placement = _case(args)
    if co_simulation is not None and co_simulation["recosimulate"] is not None:
        if not placement.is_reference:
            raise UsageError("--placement: the re-co-simulated optimisation starts from the reference placement")
        # §5.7: the loads re-co-simulated at the optimum until the placement settles
        result = optimise_recosimulated(case, co_simulation["recosimulate"], weights, tuple(args.targets),
                                        args.bounds_mm, args.bounds_deg, max_iterations=args.max_iterations,
                                        initial=co_simulation["initial"])
    else:  # loads from a file: nothing to re-co-simulate them with, they are held fixed
        result = optimise(case, weights, tuple(args.targets), args.bounds_mm, args.bounds_deg,
                          max_iterations=args.max_iterations, start=placement)
    payload = result.to_json()
    payload["weights"] = list(weights)
    payload["targets"] = list(args.targets)
    print(f"knee optimise: cost {result.cost_before:.4g} -> {result.cost_after:.4g}, "
          f"{result.evaluations} evaluations, {result.solve_time_s:.1f} s")
    return _write(args, payload, result.converged, co_simulation)


def _run_fit_implant(args: argparse.Namespace) -> int:
    """Print ``{"implant": Implant.to_json_dict()}``, or (exit 2) ``{"error": {"component", "message"}}``
    where component is the file the engine's ValueError names (null if none)."""
    from .implant import dm_mesh_poses, fit_implant

    files = {"femoral": args.femoral, "tibial": args.tibial, "patellar": args.patellar}
    try:
        implant = fit_implant(*files.values(), dm_mesh_poses() if args.frames == "dm-mesh" else None,
                              source=args.source)
    except ValueError as exc:
        message = str(exc)
        component = next((c for c, path in files.items() if message.startswith(str(path))), None)
        if component is not None:
            message = message[len(str(files[component])):].lstrip(": ")
        print(json.dumps({"error": {"component": component, "message": message}}))
        return 2
    print(json.dumps({"implant": implant.to_json_dict()}))
    return 0


def _cycle_list(text: str, flag: str) -> tuple[str, ...]:
    from .jw_gait import CYCLES

    if text.strip().lower() in ("", "none"):
        return ()
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    unknown = [n for n in names if n not in CYCLES]
    if unknown:
        raise UsageError(f"{flag}: unknown cycles {unknown}; choose from {', '.join(CYCLES)}")
    return names


def _run_validate_gait(args: argparse.Namespace) -> int:
    """JW's gait validation (``gait_validation``); exit 1 when a frame or the calibration did not converge;
    the data set missing is an error (exit 2), not a skip."""
    from .gait_validation import validate_gait
    from .jw_gait import JWDataError

    calibrate_on = _cycle_list(args.calibrate_on, "--calibrate-on")
    cycles = _cycle_list(args.cycles, "--cycles")
    if not cycles:
        raise UsageError("--cycles: name at least one cycle")
    if args.max_calibration_iterations < 1:
        raise UsageError("--max-calibration-iterations must be >= 1")
    try:
        result = validate_gait(args.ligaments, calibrate_on, cycles,
                               max_calibration_iterations=args.max_calibration_iterations)
    except (JWDataError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from exc
    payload = result.to_json()
    converged = payload["converged"] and (payload["calibration"] is None or payload["calibration"]["converged"])
    args.json.write_text(json.dumps(payload, indent=1))
    if args.write_ligaments is not None:
        if result.calibration is None:
            raise UsageError("--write-ligaments needs a calibration (--calibrate-on)")
        from .gait_validation import write_calibrated_ligaments

        write_calibrated_ligaments(payload, args.write_ligaments)
    if args.plot is not None:
        from .gait_plots import plot_cycles

        plot_cycles(payload, args.plot)
    mean = payload["validation_mean"]
    print(f"knee validate-gait ({args.ligaments}, calibrated on {','.join(calibrate_on) or 'none'}): "
          f"RMS medial {mean['rms_medial_N']:.0f} N, lateral {mean['rms_lateral_N']:.0f} N; "
          f"R² medial {mean['r2_medial']:.2f}, lateral {mean['r2_lateral']:.2f}; {result.solve_time_s:.0f} s")
    if not converged:
        print("arthroplan: some 12-DoF frames or the calibration did not converge (see the JSON)", file=sys.stderr)
        return 1
    return 0
