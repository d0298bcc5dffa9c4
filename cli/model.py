"""``solver model info``: the musculoskeletal model's muscles, moment arms and parameters."""

from __future__ import annotations

import argparse

from . import jsonout


def register(subparsers) -> None:
    """Add ``model info [--variant V] [--json]`` to the solver's sub-commands."""
    from exopareto.solver.model import DEFAULT_VARIANT, VARIANTS

    model = subparsers.add_parser("model", help="musculoskeletal model (MyoLeg) information")
    model_sub = model.add_subparsers(dest="model_command", metavar="MODEL_COMMAND")
    model.set_defaults(func=lambda args: (model.print_help(), 1)[1])
    info = model_sub.add_parser(
        "info", help="muscles, moment arms at hip 0 rad / knee 0 rad, F0 and L0 per muscle",
        description="Variants: " + "; ".join(f"{k}: {v.description}" for k, v in VARIANTS.items()),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    info.add_argument("--variant", default=DEFAULT_VARIANT, choices=sorted(VARIANTS),
                      help=f"model variant (default {DEFAULT_VARIANT})")
    info.add_argument("--json", action="store_true", help="print JSON instead of a table")
    info.add_argument("--model", help="an OpenSim .osim instead of MyoLeg (extra [opensim]): its actuated "
                                      "coordinates, muscles, crossings and parameters")
    info.set_defaults(func=run_info)


def format_table(info: dict) -> str:
    """Human-readable table of :meth:`solver.model.MuscleModel.info`."""
    lines = [
        f"model {info['model']}: {info['description']}",
        f"dofs: {', '.join(info['dofs'])}   myo-sim {info['myo_sim_version']}, "
        f"mujoco {info['mujoco_version']}",
        "moment arms at hip_flexion = 0 rad, knee_angle = 0 rad; OpenSim sign "
        "(+ = tension flexes the joint)",
        "",
        f"{'muscle':<12} {'r_hip [cm]':>10} {'r_knee [cm]':>11} {'F0 [N]':>8} {'L0 [cm]':>8} "
        f"{'l_opt [cm]':>10}  crosses",
    ]
    for name in info["muscles"]:
        r = info["moment_arms_m"][name]
        crosses = "+".join(j for j, flag in (("hip", info["crosses_hip"][name]),
                                             ("knee", info["crosses_knee"][name])) if flag)
        r_hip_cm, r_knee_cm = (round(100 * r[j], 2) + 0.0 for j in ("hip", "knee"))  # no "-0.00"
        lines.append(f"{name:<12} {r_hip_cm:>10.2f} {r_knee_cm:>11.2f} "
                     f"{info['max_isometric_force_n'][name]:>8.0f} "
                     f"{100 * info['optimal_fiber_length_m'][name]:>8.2f} "
                     f"{100 * info['published_optimal_fiber_length_m'][name]:>10.2f}  {crosses}")
    lines.append("")
    held = ", ".join(f"{k} = {v:g}" for k, v in info["held_joints_rad"].items())
    lines.append(f"held joints (rad): {held}")
    lines.append("L0 = MuJoCo's length scale (used for forces); l_opt = Rajagopal 2016's optimal "
                 "fibre length (docs/model.md)")
    return "\n".join(lines)


def run_info(args) -> int:
    if getattr(args, "model", None):
        return _run_opensim_info(args)
    from exopareto.solver.model import get_model

    info = get_model(args.variant).info()
    if args.json:
        print(jsonout.dumps(info, indent=2))
    else:
        print(format_table(info))
    return 0


def _run_opensim_info(args) -> int:
    from exopareto.solver.opensim_model import get_opensim_model

    info = get_opensim_model(args.model).info()
    if args.json:
        print(jsonout.dumps(info, indent=2))
        return 0
    print(f"model {info['model']} ({info['file']}), OpenSim {info['opensim_version']}")
    print(f"actuated coordinates: {', '.join(info['dofs'])}")
    print(f"{'muscle':<14} {'F0 [N]':>8} {'l_opt [cm]':>10} {'l_Ts [cm]':>9} {'α0 [°]':>7}  crosses")
    for m in info["muscles"]:
        print(f"{m:<14} {info['max_isometric_force_n'][m]:>8.0f} {100 * info['optimal_fiber_length_m'][m]:>10.2f} "
              f"{100 * info['tendon_slack_length_m'][m]:>9.2f} "
              f"{info['pennation_at_optimal_rad'][m] * 57.29577951308232:>7.1f}  {'+'.join(info['crosses'][m])}")
    return 0
