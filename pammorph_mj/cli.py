"""``pammorph``: the command line, a thin layer over the experiment catalogue.

    pammorph list
    pammorph run ID [--quick] [--out DIR] [--spawn] [--set KEY=VALUE ...]
    pammorph run all [--quick]            (then writes runs/index.md and runs/report.rrd)
    pammorph sweep ID --grid KEY=V1,V2 ... [--workers N | --scheduler tcp://HOST:PORT | --serial]

Every expected error (unknown id, bad option, parameter out of range) is one line on stderr
and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from pammorph_mj.errors import PammorphError, SimulationDiverged


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="pammorph", description="pammorph_mj experiments")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="name the experiments")
    run = sub.add_parser("run", help="run an experiment into runs/ID/")
    run.add_argument("id", help="experiment id, or 'all'")
    run.add_argument("--quick", action="store_true", help="reduced sizes, as the tests use")
    run.add_argument("--out", type=Path, default=None, help="output folder (default runs/ID)")
    run.add_argument("--spawn", action="store_true", help="open the rerun viewer as well")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override one parameter of the definition (TOML value syntax)")
    from pammorph_mj import sweep
    sweep.add_sweep_parser(sub)
    return p


def _parse_overrides(items):
    import tomllib
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise _UsageError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            out[key] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = value
    return out


def _run_one(exp, args, out_dir: Path):
    from pammorph_mj import recording
    t0 = time.perf_counter()
    try:
        result = exp.run(quick=args.quick, overrides=_parse_overrides(args.set))
    except SimulationDiverged as exc:
        if exc.partial is not None:
            recording.write_all(exc.partial, out_dir, spawn=False)
            print(f"pammorph: partial results kept in {out_dir}", file=sys.stderr)
        raise
    wall = time.perf_counter() - t0
    result.summary.setdefault("wall_time_s", wall)
    paths = recording.write_all(result, out_dir, spawn=args.spawn)
    print(f"{exp.id}: {len(paths)} files in {out_dir} ({wall:.1f} s)")
    return result


def main(argv=None) -> int:
    os.environ.setdefault("MUJOCO_GL", "disable")
    try:
        args = _parser().parse_args(argv)
        from pammorph_mj import experiments
        if args.command == "list":
            for exp in experiments.catalogue().values():
                print(f"{exp.id:20s} {exp.thesis:24s} {exp.title}")
            return 0
        if args.command == "sweep":
            from pammorph_mj import sweep
            return sweep.main_sweep(args)
        if args.id == "all":
            from pammorph_mj import blueprints, report
            base = args.out or Path("runs")
            t0 = time.perf_counter()
            browse = blueprints.ReportRecording(base / blueprints.REPORT_RRD)  # every experiment, one tab each
            for exp in experiments.catalogue().values():
                browse.add(_run_one(exp, args, base / exp.id))
            browse.close()
            print(f"all: {time.perf_counter() - t0:.1f} s; report: {report.write_report(base)}, {browse.path}")
            return 0
        exp = experiments.get(args.id)
        _run_one(exp, args, args.out or Path("runs") / exp.id)
        return 0
    except _UsageError as exc:
        print(f"pammorph: {exc}", file=sys.stderr)
        return 2
    except PammorphError as exc:
        print(f"pammorph: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pammorph: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
