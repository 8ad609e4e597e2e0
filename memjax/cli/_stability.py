"""``memjax stability``: modal tables, stability maps, root locus and limit cycle of the shimmy
model (paper Section 6.2) about straight running."""

from __future__ import annotations

import sys

from ._args import output_folder


def add_parser(subparsers):
    """Add the ``stability`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser("stability", help="modal table, stability maps, critical speed "
                              "and limit cycle of the shimmy model")
    p.add_argument("--out", default="stability_out", type=output_folder,
                   help="output folder, created if missing (default: %(default)s)")
    p.add_argument("--v-min", type=float, default=2.0, help="lowest speed [m/s] (default: "
                   "%(default)s)")
    p.add_argument("--v-max", type=float, default=80.0, help="highest speed [m/s] (default: "
                   "%(default)s)")
    p.add_argument("--n-speeds", type=int, default=64, help="speeds on the map (default: "
                   "%(default)s)")
    p.add_argument("--n-values", type=int, default=64, help="loads / trails on the maps "
                   "(default: %(default)s)")
    p.add_argument("--reciprocal-caster-torque", action="store_true",
                   help="the model variant in which the suspension acts back on the steering")
    p.add_argument("--no-limit-cycle", action="store_true",
                   help="skip the long simulations above the critical speed")
    p.add_argument("--damped-variant", action="store_true",
                   help="also fit the parallel suspension damper c_p to Table 5 and rerun "
                   "Tables 4-5 with it (a few minutes)")
    p.set_defaults(func=run)
    return p


def _check(args) -> str | None:
    if not 0.0 < args.v_min < args.v_max <= 150.0:
        return (f"--v-min and --v-max must satisfy 0 < v_min < v_max <= 150 m/s "
                f"(got {args.v_min}, {args.v_max})")
    for name in ("n_speeds", "n_values"):
        value = getattr(args, name)
        if not 2 <= value <= 512:
            return f"--{name.replace('_', '-')} must be in 2..512 (got {value})"
    return None


def run(args) -> int:
    """Run the study; bad input gives one line on stderr and exit code 2."""
    problem = _check(args)
    if problem is not None:
        print(f"memjax stability: {problem}", file=sys.stderr)
        return 2
    from ..models import shimmy
    from ..studies.stability import damped_report, stability_report

    base = shimmy.ShimmyParams(reciprocal_caster_torque=args.reciprocal_caster_torque)
    summary = stability_report(args.out, base=base, v_min=args.v_min, v_max=args.v_max,
                               n_speeds=args.n_speeds, n_values=args.n_values,
                               limit_cycle=not args.no_limit_cycle)
    for load, crossings in summary["critical_speeds"].items():
        text = ", ".join(f"{c['kind']} at {c['speed']:.2f} m/s" for c in crossings) or "none"
        print(f"{load:>4} load: stability {text} in {args.v_min:g}-{args.v_max:g} m/s")
    if args.damped_variant:
        rep = damped_report(args.out)
        print(f"parallel damper fitted to Table 5: c_p = {rep['c_p']:.0f} N·s/m "
              f"(loss {rep['fit']['loss_at_c_p']:.3f}); damped_variant.json/.md")
    print(f"wrote modal_table.csv/.md, stability maps, root locus into {args.out}")
    return 0
