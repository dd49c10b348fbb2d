"""``python -m stabcheck simulate``: run the closed loop (or the free string) and report its monitors.

``--loop continuous`` (default) integrates the controller states by the L-stable
ROS2 step and repeats the run at dt/2 to say whether the result is converged;
``--loop sampled`` is the digital implementation at the given dt (explicit AB2),
refused with the dt it needs where that step is unstable.  Every number printed
belongs to the loop named in the output's first line.

Exit status: 0 when the verdict is "ok", 1 when the run shows a problem (the
constraint is left, a non-finite value appears, the input saturates most of the
time, chatters or the controller states run away), 2 for bad input or a refused step.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import sim
from sim.continuous import continuous_loop
from sim.monitors import compute_monitors
from sim.plots import paper_figures
from stabcheck.cli.common import EXIT_FAIL, EXIT_OK, CommandError, overrides_from, print_json
from stabcheck.cli.limits import add_budget_options, check_budget, check_run_options, estimate
from stabcheck.cli.progress import Progress
from stabcheck.files import check_output_dir, check_output_file
from stabcheck.model.params import resolve_design

#: the simulator's defaults (each written once, in sim.SimSettings)
DEFAULTS = sim.SimSettings()

HELP = "simulate the closed loop (or the free string, --free) by finite differences"

EXAMPLES = """\
examples:
  python -m stabcheck simulate --gains paper                    the paper's loop over 20 s, its monitors
  python -m stabcheck simulate --free --t-end 5 --json          the string without control, as JSON
  python -m stabcheck simulate --omega-x 1e-6 --save run.npz    a slow Nussbaum gain; keep the trajectory
  python -m stabcheck simulate --plots figures/                 the paper's Figures 2-7 as PNG files
"""


def add_run_options(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``simulate`` and ``converge``."""
    sim_group = parser.add_argument_group("simulation (defaults: the paper's Section IV where it says)")
    sim_group.add_argument("--omega-x", type=float, default=None, metavar="W",
                           help="Nussbaum gain omega_x of (25) (default: the gains' omega_x, 1 for the paper)")
    sim_group.add_argument("--x0", type=float, default=0.0, metavar="X", help="x(0) (default 0)")
    sim_group.add_argument("--ub0", type=float, default=0.0, metavar="U", help="ub(0) (default 0)")
    sim_group.add_argument("--t-end", type=float, default=DEFAULTS.t_end, metavar="T",
                           help=f"horizon in s (default {DEFAULTS.t_end:g})")
    sim_group.add_argument("--dt", type=float, default=DEFAULTS.dt, metavar="DT",
                           help=f"time step (default {DEFAULTS.dt:g})")
    sim_group.add_argument("--dz", type=float, default=DEFAULTS.dz, metavar="DZ",
                           help=f"grid spacing (default {DEFAULTS.dz:g})")
    sim_group.add_argument("--pddot", choices=("model", "difference"), default="model",
                           help="how the controller obtains p_tt'(s,t) for (20): from the semi-discrete model "
                                "(default) or a causal difference of p_t'(s,t)")
    sim_group.add_argument("--controller-uses-d", action="store_true",
                           help="let the model-based p_tt'(s,t) estimate use the true d(t)")
    sim_group.add_argument("--no-disturbance", action="store_true", help="d(t) = 0 instead of 0.1 sin(2t)")
    sim_group.add_argument("--p0-slope", type=float, default=None, metavar="A",
                           help="initial deflection p(z,0) = A z (default 0.1, the paper's)")
    sim_group.add_argument("--loop", choices=("continuous", "sampled"), default="continuous",
                           help="continuous (default): the controller states (ub, x) by an L-stable implicit "
                                "step, for what the continuous-time loop does; sampled: the digital "
                                "implementation at --dt (explicit AB2), refused beyond its stability limit")
    add_budget_options(parser)


def register(subparsers: Any, common: Callable[..., argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser("simulate", parents=[common(with_mode=False)], help=HELP, description=HELP,
                                   epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--free", action="store_true", help="u = 0: the string without control")
    add_run_options(parser)
    parser.add_argument("--store-every", type=int, default=DEFAULTS.store_every, metavar="K",
                        help=f"store every K-th time level (default {DEFAULTS.store_every})")
    parser.add_argument("--save", metavar="FILE.npz", default=None, help="save the trajectory")
    parser.add_argument("--plots", metavar="DIR", default=None,
                        help="write the paper's Figures 2-7 and x(t), N(x(t)) as PNG files (runs the free "
                             "string too for Figures 2 and 4)")


def design_from(args: argparse.Namespace) -> tuple[Any, Any]:
    design, aux = resolve_design(args.gains, overrides_from(args))
    if aux:
        raise CommandError(f"the simulator does not use the auxiliary parameters {', '.join(sorted(aux))}")
    return design.plant, design.gains


def run_kwargs(args: argparse.Namespace) -> dict[str, Any]:

    kwargs: dict[str, Any] = {"omega_x": args.omega_x, "x0": args.x0, "ub0": args.ub0, "t_end": args.t_end,
                              "dt": args.dt, "dz": args.dz, "pddot_estimate": args.pddot,
                              "controller_uses_d": args.controller_uses_d, "loop": args.loop}
    if args.no_disturbance:
        kwargs["disturbance"] = sim.Disturbance.none()
    if args.p0_slope is not None:
        slope = float(args.p0_slope)

        def initial_deflection(z: Any) -> Any:
            return slope * z

        initial_deflection.__name__ = f"{slope!r}*z"
        kwargs["p0"] = initial_deflection
    return kwargs


def run(args: argparse.Namespace) -> int:

    plant, gains = design_from(args)
    check_run_options(args)
    s = float(plant.s)
    runs: tuple[tuple[float, float], ...] = ((1.0, 1.0),)
    fast_runs: tuple[tuple[float, float], ...] = ()
    if not args.free and args.loop == "continuous":
        # the convergence check at dt/2 where dt resolves the controller, else (not known before the run)
        # the fast-Nussbaum method at (dt, dz) and (dt/2, dz/2): the estimate counts both branches
        runs += ((0.5, 1.0),)
        fast_runs = ((1.0, 1.0), (0.5, 0.5))
    if args.plots and not args.free:
        runs += ((1.0, 1.0),)  # the free string for Figures 2 and 4
    check_budget(args, estimate(t_end=args.t_end, dt=args.dt, dz=args.dz, s=s, store_every=args.store_every,
                                runs=runs, fast_runs=fast_runs))
    if args.save is not None:
        check_output_file(args.save, "--save", ".npz")
    if args.plots is not None:
        check_output_dir(args.plots, "--plots")
    kwargs = run_kwargs(args)
    bar = Progress("simulate", enabled=not args.quiet)
    extra: dict[str, Any] = {"loop": args.loop}
    try:
        if args.free or args.loop != "continuous":
            traj = sim.simulate(plant, gains, free=args.free, store_every=args.store_every, progress=bar.fraction,
                                **kwargs)
            monitors = compute_monitors(traj)
            extra["converged"] = None
            extra["convergence"] = ("the free string (no controller): see `converge --free`" if args.free else
                                    "not applicable: the sampled loop is the digital implementation at "
                                    f"dt = {args.dt:g}")
        else:
            loop_kwargs = {k: v for k, v in kwargs.items() if k != "loop"}
            result = continuous_loop(plant, gains, store_every=args.store_every, **loop_kwargs)
            traj, monitors = result.trajectory, result.monitors
            extra.update(result.to_dict())
    except (sim.SimulationError, sim.StabilityError, sim.GridError, ValueError) as exc:
        raise CommandError(str(exc)) from None
    finally:
        bar.close()
    extra["parameters"] = traj.parameters
    if args.save:
        extra["saved"] = str(traj.save_npz(args.save))
    if args.plots:

        free_traj = traj if args.free else sim.simulate(plant, gains, free=True, store_every=args.store_every,
                                                        **kwargs)
        files = paper_figures(None if args.free else traj, free_traj, args.plots)
        extra["plots"] = [str(f) for f in files]
    if args.json:
        out = monitors.to_dict()
        out.update(extra)
        print_json(out)
    else:
        print_table(monitors.to_dict(), traj.parameters, extra)
    return EXIT_OK if monitors.verdict_code == "ok" else EXIT_FAIL


def _g(value: Any, spec: str = ".6g") -> str:
    """A number for the table; "n/a" where the monitors have none (a non-finite value)."""
    return "n/a" if value is None else format(value, spec)


def _percent(fraction: float | None) -> float | None:
    return None if fraction is None else 100 * fraction


def _converged_note(extra: dict[str, Any]) -> str:
    if extra.get("converged") is None:
        return str(extra.get("convergence", ""))
    check = extra["convergence"]
    if extra["converged"] and "stop_times" in check:
        return (f"converged: yes ({check['compared']}: the same stop, at t = {check['stop_times'][0]:.6g} and "
                f"{check['stop_times'][1]:.6g} s, and tips within {check['rtol']:g} B; {check['phase_dependent']})")
    if extra["converged"]:
        return (f"converged: yes (the run at dt/2 agrees to {check['rtol']:g} of each quantity's size up to "
                f"t = {check['compared_until']:.6g} s)")
    return "converged: NO (" + "; ".join(check["problems"]) + ")"


def _phase_row(mon: dict[str, Any], extra: dict[str, Any]) -> str:
    ros2 = extra.get("ros2_max_phase_step")
    if ros2 is not None:
        return (f"not resolvable (max |x'| dt = {ros2:.3g} rad on the ROS2 run): phase-dependent signals are "
                "cycle means (docs/continuous-loop.md)")
    return (f"max |x'| dt = {_g(mon['max_phase_step'], '.3g')} rad "
            f"({'resolved' if mon['phase_resolved'] else 'NOT resolved'})")


def print_table(mon: dict[str, Any], params: dict[str, Any], extra: dict[str, Any]) -> None:
    mode = "free string (u = 0)" if params["free"] else f"closed loop, {extra.get('loop', 'continuous')} loop"
    if extra.get("method"):
        mode += f" by the {extra['method']}"
    print(f"{mode}: t_end = {params['t_end']:g} s, dt = {params['dt']:g}, dz = {params['dz']:g}, "
          f"omega_x = {params['omega_x']:g}, x0 = {params['x0']:g}, ub0 = {params['ub0']:g}, "
          f"p_tt'(s,t) from {params['pddot_estimate']}")
    note = _converged_note(extra)
    if extra.get("converged") is None:
        short = "free string" if params["free"] else f"sampled loop at dt = {params['dt']:g}, not a convergence claim"
    else:
        short = "converged under refinement: " + ("yes" if extra["converged"] else "NO, see below")
    breach = "none" if mon["first_breach_time"] is None else f"t = {mon['first_breach_time']:.6g} s"
    rows = [
        ("max |p(s,t)|", f"{_g(mon['max_abs_boundary_deflection'])}  (B = {mon['B']:g})"),
        ("first breach of B", f"{breach}  [{short}]"),
        ("max |u|", f"{_g(mon['max_abs_u'])}  (uM = {mon['uM']:g})"),
        ("max |ub|", f"{_g(mon['max_abs_ub'])}"),
        ("x range", f"[{_g(mon['x_min'])}, {_g(mon['x_max'])}]"),
        ("N(x) range", f"[{_g(mon['N_min'])}, {_g(mon['N_max'])}]"),
        ("sign changes of u", f"{mon['u_sign_changes']} ({_g(mon['sign_changes_per_second'], '.3g')} per s)"),
        ("time saturated", f"{_g(_percent(mon['saturated_fraction']), '.2f')}%"),
        ("finite", str(mon["finite"])),
        ("x's phase per step", "-" if params["free"] else
         _phase_row(mon, extra)),
        ("t_end reached", f"{mon['t_end_reached']} (stopped at t = {mon['stop_time']:.6g} s: {mon['stop_reason']})"),
    ]
    for name, value in rows:
        print(f"  {name:<20} {value}")
    print(f"verdict: {mon['verdict']}")
    print(f"convergence: {note}")
    if "saved" in extra:
        print(f"saved: {extra['saved']}")
    for path in extra.get("plots", []):
        print(f"plot: {path}")
