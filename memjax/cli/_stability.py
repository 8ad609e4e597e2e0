"""``memjax stability``: modal tables, stability maps, root locus and limit cycle of the shimmy
model (paper Section 6.2) about straight running."""

from __future__ import annotations

from ._args import UsageError, bounded_float, bounded_int, make_folder, planned_folder

#: Speeds of the maps [m/s]: above 0 (the slip-angle dynamics of eq 78 and the linearisation
#: about straight running need a rolling wheel), at most 150 m/s (540 km/h, above any road
#: vehicle's speed; the same bound as ``ShimmyParams.v``).
SPEED_RANGE = (0.0, 150.0)
#: Points per map axis: at least 2 (a map needs two), at most 512 (each point is one eigenvalue
#: problem of the linearised model, per speed).
POINTS_RANGE = (2, 512)


def add_parser(subparsers):
    """Add the ``stability`` subcommand to an ``argparse`` subparsers object."""
    speed = bounded_float(*SPEED_RANGE, "m/s")
    points = bounded_int(*POINTS_RANGE)
    lo, hi = SPEED_RANGE
    p = subparsers.add_parser(
        "stability", help="modal table, stability maps, critical speed and limit cycle of the "
        "shimmy model",
        description="Linearise the shimmy model (paper Section 6) about straight running and "
        "write its modal table at the paper's three loads (both methods), the stability maps "
        "over speed x load and speed x pneumatic trail with the critical-speed curve, the root "
        "locus of the steering modes, the critical speeds of each load and, above the "
        "full-load critical speed, the limit-cycle amplitudes from long simulations "
        "(CSV, Markdown, PNG, stability.json). Method and results: docs/stability.md.")
    p.add_argument("--out", default="stability_out", type=planned_folder,
                   help="output folder, created if missing (default: %(default)s)")
    p.add_argument("--v-min", type=speed, default=2.0,
                   help=f"lowest speed [m/s], in ({lo:g}, {hi:g}] and below --v-max: the "
                   "model needs a rolling wheel, and 150 m/s is above any road vehicle's "
                   "speed (default: %(default)s)")
    p.add_argument("--v-max", type=speed, default=80.0,
                   help=f"highest speed [m/s], in ({lo:g}, {hi:g}] (default: %(default)s)")
    p.add_argument("--n-speeds", type=points, default=64,
                   help=f"speeds on the map, {POINTS_RANGE[0]}..{POINTS_RANGE[1]}: each is one "
                   "eigenvalue problem per load or trail (default: %(default)s)")
    p.add_argument("--n-values", type=points, default=64,
                   help=f"loads / trails on the maps, {POINTS_RANGE[0]}..{POINTS_RANGE[1]} "
                   "(default: %(default)s)")
    p.add_argument("--reciprocal-caster-torque", action="store_true",
                   help="the model variant in which the suspension acts back on the steering")
    p.add_argument("--no-limit-cycle", action="store_true",
                   help="skip the long simulations above the critical speed")
    p.add_argument("--no-progress", action="store_true",
                   help="do not announce the phases on stderr")
    p.add_argument("--damped-variant", action="store_true",
                   help="also fit the parallel suspension damper c_p to Table 5 and rerun "
                   "Tables 4-5 with it (a few minutes)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Run the study; bad input raises :class:`UsageError` (one line on stderr, exit code 2)
    before the output folder is made."""
    if not args.v_min < args.v_max:
        raise UsageError(f"--v-min must be below --v-max (got {args.v_min:g} and "
                         f"{args.v_max:g} m/s)")
    make_folder(args.out)
    from ..models import shimmy
    from ..paper.stability import damped_report, stability_report

    base = shimmy.ShimmyParams(reciprocal_caster_torque=args.reciprocal_caster_torque)
    summary = stability_report(args.out, base=base, v_min=args.v_min, v_max=args.v_max,
                               n_speeds=args.n_speeds, n_values=args.n_values,
                               limit_cycle=not args.no_limit_cycle,
                               progress=not args.no_progress)
    for load, crossings in summary["critical_speeds"].items():
        print(stability_sentence(load, summary["sprung_mass_kg"][load], crossings,
                                 summary["stable_at_v_min"][load], args.v_min, args.v_max))
    files = list(summary["files"])
    if args.damped_variant:
        rep = damped_report(args.out, progress=not args.no_progress)
        files += ["damped_variant.json", "damped_variant.md"]
        print(f"parallel damper fitted to Table 5: c_p = {rep['c_p']:.0f} N·s/m "
              f"(loss {rep['fit']['loss_at_c_p']:.3f})")
    print(wrote_line(args.out, files))
    return 0


def stability_sentence(load: str, sprung_mass: float, crossings, stable_at_v_min: bool,
                       v_min: float, v_max: float) -> str:
    """One line on straight running at one load over the speeds searched, e.g. "full load
    (m_b = 960 kg): stable at 2 m/s, unstable from 13.97 m/s, stable again from 68.40 m/s
    (speeds 2-80 m/s searched)".

    **Arguments:**

    - `load`: the load case's name (``"none"``, ``"half"``, ``"full"``); `sprung_mass` [kg].
    - `crossings`: ``[{"kind": "loss" or "regain", "speed": m/s}, ...]`` in increasing speed
      (``stability.json``'s ``critical_speeds``).
    - `stable_at_v_min`: whether straight running is stable at `v_min`.
    - `v_min`, `v_max`: the speeds searched [m/s].
    """
    name = "no load" if load == "none" else f"{load} load"
    state = "straight running " + ("stable" if stable_at_v_min else "unstable")
    span = f"{v_min:g}-{v_max:g} m/s"
    head = f"{name} (m_b = {sprung_mass:.0f} kg): "
    if not crossings:
        return head + f"{state} at every speed of {span} (no critical speed)"
    events, was_stable = [], stable_at_v_min
    for c in crossings:
        if c["kind"] == "loss":
            events.append(f"unstable from {c['speed']:.2f} m/s")
        else:
            events.append(f"stable {'again ' if was_stable else ''}from {c['speed']:.2f} m/s")
            was_stable = True
    return head + f"{state} at {v_min:g} m/s, " + ", ".join(events) + f" (speeds {span} searched)"


def wrote_line(out: str, files) -> str:
    """The closing line: every file written, in the order written."""
    return f"wrote into {out}: " + ", ".join(files)
