"""``python -m kuavo_bringup.cli COMMAND``: the Python side of ``./kuavo``.

``./kuavo`` prepares the venv and the colcon build, then calls this module for
every command that runs project code.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def bench_main(argv: list[str]) -> int:
    from kuavo_bringup.benchmarks import BENCHMARKS
    from kuavo_bringup.timing import format_table

    parser = argparse.ArgumentParser(prog="kuavo bench", description="Run benchmarks; print a table, write JSON.")
    parser.add_argument("names", nargs="*", help=f"benchmarks to run (default: all of {', '.join(BENCHMARKS)})")
    parser.add_argument("--quick", action="store_true", help="few repeats, well under a minute")
    parser.add_argument("--json", type=Path, default=None, help="write the records to this file")
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in BENCHMARKS]
    if unknown:
        parser.error(f"unknown benchmark(s) {unknown}; available: {', '.join(BENCHMARKS)}")
    results = []
    for name in args.names or list(BENCHMARKS):
        results.extend(BENCHMARKS[name](args.quick))
    print(format_table(results))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps([r.to_json() for r in results], indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print(
            "usage: python -m kuavo_bringup.cli "
            "{demo,run,bench,review,compare,calibrate,generate-model,plan-library,case1-sweep,graph,cmd} [ARGS...]",
            file=sys.stderr,
        )
        return 2
    command, rest = argv[0], argv[1:]
    if command == "demo":
        from kuavo_bringup.demo import main as demo_main

        return demo_main(rest)
    if command == "bench":
        return bench_main(rest)
    if command == "calibrate":
        from kuavo_description.calibration import main as calibrate_main

        return calibrate_main(rest)
    if command == "graph":
        from kuavo_bringup.ros_cli import graph_main

        return graph_main(rest)
    if command == "cmd":
        from kuavo_bringup.ros_cli import cmd_main

        return cmd_main(rest)
    if command == "review":
        from kuavo_bringup.review import main as review_main

        return review_main(rest)
    if command == "compare":
        from kuavo_bringup.compare import main as compare_main

        return compare_main(rest)
    if command == "case1-sweep":
        from kuavo_bringup.case1 import main as case1_main

        return case1_main(rest)
    if command == "run":
        from kuavo_bringup.seed_runs import main as run_main

        return run_main(rest)
    if command == "plan-library":
        from cdm_planner.library import main as library_main

        return library_main(rest)
    if command == "generate-model":
        from kuavo_description.model_builder import main as generate_main

        return generate_main(rest)
    print(f"unknown command {command!r}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
