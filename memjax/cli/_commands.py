"""The subcommands: each creates its output folder (its arguments are all checked by then),
runs a study through its public API and prints a short closing summary (where the files
went, the headline result)."""

from __future__ import annotations

from ._args import make_folder


def _files(out, names) -> str:
    return "\n".join(f"  {out / name}" for name in names)


def reproduce(args) -> int:
    from ..paper.reproduction import reproduce as run

    make_folder(args.out)
    summary = run(out=args.out, progress=not args.no_progress)
    lo4, hi4 = summary["table4_error_range"]
    lo5, hi5 = summary["table5_error_range"]
    p4, p5 = summary["paper_table4_error_range"], summary["paper_table5_error_range"]
    print(f"memjax reproduce: done in {summary['elapsed_s']['total']:.0f} s; files in "
          f"{args.out}:\n{_files(args.out, summary['files'] + ['summary.json'])}")
    print(f"classical vs integrated, relative error range over the cases that ran to the "
          f"end: Table 4 (pulse, PTP) {_range(lo4, hi4)} (paper {p4[0]:.2%}-{p4[1]:.2%}); "
          f"Table 5 (random, RMS) {_range(lo5, hi5)} (paper {p5[0]:.2%}-{p5[1]:.2%})")
    for table in ("4", "5"):
        for case, stop in summary.get(f"table{table}_stopped", {}).items():
            runs = "; ".join(f"{m}: {msg}" for m, msg in stop["runs"].items())
            print(f"  Table {table} case {case}: stopped at t = {stop['t_stop']:.3f} s ({runs});"
                  f" its values cover [0, {stop['window_end']:.3f}] s only (table{table}.md)")
    return 0


def _range(lo, hi) -> str:
    return "none ran to the end" if lo is None else f"{lo:.2%}-{hi:.2%}"


def calibrate(args) -> int:
    from ..paper.reproduction import calibrate as run

    make_folder(args.out)
    result = run(out=args.out, steps=args.steps, progress=not args.no_progress)
    print(f"memjax calibrate: done; files in {args.out}:\n"
          f"{_files(args.out, ['calibration.json', 'calibration.md'])}")
    if "result" in result:
        fit = result["result"]
        print("fitted: " + ", ".join(f"{k} = {v:.4g}" for k, v in fit.items()
                                     if k not in ("best_step",)))
        return 0
    print(f"memjax calibrate: {result.get('failed', 'no result')}")
    return 1


def demo(args) -> int:
    from ..models.examples import figure4_demo

    if args.out is not None:
        make_folder(args.out)
    figure4_demo(out=None if args.out is None else str(args.out))
    if args.out is not None:
        print(f"memjax demo: figure in {args.out / 'figure4_demo.png'}")
    return 0
