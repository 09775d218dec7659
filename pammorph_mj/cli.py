"""``pammorph``: the command line, a thin layer over the experiment catalogue.

    pammorph list
    pammorph show ID                      (every parameter: default, quick value, unit, range; model files)
    pammorph run ID [--quick] [--out DIR] [--spawn] [--set KEY=VALUE ...] [--model-parameters SUMMARY.json]
                    [--format png,svg,pdf] [--quiet]
                    [--workers N | --scheduler tcp://HOST:PORT] [--yes]     (the last three: cell-design)
    pammorph compare RUN_A RUN_B [--out DIR]   (figures that differ, and an overlay of their curves)
    pammorph run all [--quick]            (then writes runs/index.md and runs/report.rrd)
    pammorph sweep ID --grid KEY=V1,V2 ... [--workers N | --scheduler tcp://HOST:PORT | --serial]
    pammorph view MODEL                   (MuJoCo's viewer on spta, xframe, cell or skin)

Exit status and what stays on disk:

* 0: the run finished; ``--out`` holds its outputs, ``summary.json`` says ``"complete": true``.
* 2: bad input (unknown id, bad option, a parameter of the wrong type or out of range, an
  unusable ``--out``, a folder locked by another run): one line on stderr, found before any
  computation; ``--out`` is untouched.
* 3: the simulation failed (diverged): ``--out`` holds what it had recorded, with
  ``"complete": false`` and the time and state of the failure; one line on stderr.
* 130 (SIGINT) / 143 (SIGTERM): interrupted; as for 3 when the interrupt came during the
  computation; an interrupt while writing leaves ``--out`` as it was.
* 1: an unexpected internal error: one line (``PAMMORPH_TRACEBACK=1`` prints the traceback),
  what was computed is kept as for 3; or the outputs could not be written (a full disk): one
  line, ``--out`` as it was.

``--set KEY=VALUE`` overrides an experiment parameter (``[params]`` of its definition) or a model
parameter of the data files, ``model.FILE.SECTION.KEY`` (``--set model.cell.mechanism.efficiency=0.9``,
``--set model.xframe.pam.geometry.braid_angle_deg=27``): FILE is a file stem of
``pammorph_mj/data/`` or ``skin/``, the rest the key's TOML path in it. Every run records the model
files it read (after overrides) in ``summary.json`` ``model_parameters``;
``--model-parameters SUMMARY.json`` reruns with exactly those values.

``--out`` is replaced whole and atomically (:mod:`pammorph_mj.output.rundir`): it holds the previous
complete result or the new one, never a mix, also after a power cut (fsync before and after the
swap). It may not be the working folder or one of its parents; a symbolic link is followed (the
link stays). ``--spawn`` opens the rerun viewer found beside this interpreter (or on ``PATH``)
once the results are written; without one it is refused before anything is computed.

Options and overrides that would have no effect are refused: ``--workers``/``--scheduler``/
``--yes`` for an experiment without them, and a ``model.*`` override of a file (or a key) that
the run did not use (that one after the run, which then writes nothing: exit 2).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from pathlib import Path

from pammorph_mj import compare, sweep, viewer
from pammorph_mj.core import overrides, scheduler
from pammorph_mj.core.errors import PammorphError, SimulationDiverged, Terminated
from pammorph_mj.core.inputs import parse_value
from pammorph_mj.models import parameters
from pammorph_mj.output import blueprints, outcome, provenance, recording, report, rundir
from pammorph_mj.output.recording import FORMATS

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_FAILED = 0, 1, 2, 3
EXIT_SIGINT, EXIT_SIGTERM = 130, 143


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise _UsageError(message)


class _UsageError(Exception):
    pass


class _RunEnded(Exception):
    """A run that ended without a complete result: exit ``code``, one-line ``message``."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


def _interrupt_code(exc: BaseException) -> int:
    if isinstance(exc, Terminated) or getattr(exc, "signal_name", "") == "SIGTERM":
        return EXIT_SIGTERM
    return EXIT_SIGINT


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="pammorph", description="pammorph_mj experiments")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="name the experiments")
    show = sub.add_parser("show", help="an experiment's parameters (default, quick, unit, range) and model files")
    show.add_argument("id", help="experiment id")
    cmp_ = sub.add_parser("compare", help="the figures two runs differ in, and an overlay of their curves")
    cmp_.add_argument("run_a", type=Path, help="a run folder (runs/ID) or its summary.json")
    cmp_.add_argument("run_b", type=Path, help="the other run")
    cmp_.add_argument("--out", type=Path, default=None, help="overlay folder (default runs/compare-A-vs-B)")
    cmp_.add_argument("--rtol", type=float, default=1e-9, help="relative change below which figures count as equal")
    run = sub.add_parser("run", help="run an experiment into runs/ID/ (pammorph show ID: its parameters)")
    run.add_argument("id", help="experiment id, or 'all'")
    run.add_argument("--quick", action="store_true", help="reduced sizes, as the tests use")
    run.add_argument("--out", type=Path, default=None, help="output folder (default runs/ID)")
    run.add_argument("--spawn", action="store_true", help="open the rerun viewer as well")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="override one parameter of the definition, or a model parameter "
                          "model.FILE.SECTION.KEY of the data files (TOML value syntax)")
    run.add_argument("--workers", type=int, default=None,
                     help="process pool size of an experiment that evaluates in parallel (cell-design)")
    run.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                     help="Dask scheduler of an experiment that evaluates in parallel (cell-design)")
    run.add_argument("--yes", action="store_true",
                     help="run a study larger than its size limit (cell-design max_evaluations)")
    run.add_argument("--model-parameters", type=Path, default=None, metavar="SUMMARY.json",
                     help="run with the model parameters recorded in a summary.json (--set wins)")
    run.add_argument("--format", default="png", metavar="png,svg,pdf",
                     help="figure file formats, comma-separated (default png)")
    run.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    sweep.add_sweep_parser(sub)
    view = sub.add_parser("view", help="open MuJoCo's interactive viewer on a model (needs a display)")
    view.add_argument("model", help="spta, xframe, cell, skin or pam_arm")
    view.add_argument("--skin-pressure-kpa", type=float, default=0.0,
                      help="cell: the pressure on the skin at start (kPa, 0-20; also a slider)")
    view.add_argument("--skin", choices=viewer.SKINS, default="fe",
                      help="cell: the converged FE skin of the model file (fe, default) or the "
                           "finite-difference flex skin (fd)")
    models = sub.add_parser("models", help="regenerate mjcf/*/model.xml, scene.xml and native/README.md's "
                                           "tables from the data files and the plugin contracts")
    models.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file is out of date")
    return p


def _parse_overrides(items):
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise _UsageError(f"--set expects KEY=VALUE, got {item!r}")
        out[key] = parse_value(value, f"--set {key}")
    return out


def _model_parameters_file(path) -> dict:
    """``--model-parameters FILE``: the ``model_parameters`` of a run's summary.json as overrides."""
    if path is None:
        return {}
    import json
    try:
        with open(path) as fh:
            doc = json.load(fh)
    except (OSError, ValueError) as exc:   # JSONDecodeError, UnicodeDecodeError, a 5000-digit integer
        raise _UsageError(f"--model-parameters {path}: cannot read it as JSON ({_one_line(exc)[:200]})") from None
    mp = doc.get("model_parameters", doc) if isinstance(doc, dict) else None
    if not isinstance(mp, dict) or not all(isinstance(v, dict) for v in mp.values()):
        raise _UsageError(f"--model-parameters {path}: expected a summary.json with model_parameters "
                          "(file stem -> table)")
    _complete_record(path, mp)
    return parameters.check(overrides.from_model_parameters(mp), f"--model-parameters {path}")


def _complete_record(path, mp: dict) -> None:
    """Every table and key of a recorded model file is in the record: a deleted one would fall
    back silently to the file's current value."""
    files = overrides.model_files()

    def walk(doc, rec, where):
        for key, value in doc.items():
            if key not in rec:
                kind = "table" if isinstance(value, dict) else "key"
                raise _UsageError(f"--model-parameters {path}: the record of {where} lacks the {kind} {key!r} "
                                  "that the file has (deleted?); a record holds every value of the files it read")
            if isinstance(value, dict) and isinstance(rec[key], dict):
                walk(value, rec[key], f"{where[:-1]}.{key}]" if where.endswith("]") else f"{where} [{key}]")

    for stem, doc in mp.items():
        if stem in files:
            walk(overrides._raw(files[stem]), doc, f"{files[stem].parent.name}/{stem}.toml")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _formats(text: str) -> tuple[str, ...]:
    out = tuple(dict.fromkeys(f.strip().lower().lstrip(".") for f in str(text).split(",") if f.strip()))
    bad = [f for f in out if f not in FORMATS]
    if not out or bad:
        raise _UsageError(f"--format {text!r}: allowed: a comma-separated list of {', '.join(FORMATS)}")
    return out


def _keep(folder, result) -> bool:
    """Writes ``result`` into the folder's temporary copy and swaps it in; False if a second
    interrupt or a failed write (a full disk) stopped it (``--out`` then stays as it was)."""
    try:
        recording.write_all(result, folder.fresh())
        folder.commit()
        return True
    except (KeyboardInterrupt, OSError):
        return False


def _viewer(args):
    """``--spawn``: the rerun viewer, found before any computation (exit 2 without one)."""
    if not getattr(args, "spawn", False):
        return None
    viewer = recording.find_viewer()
    if viewer is None:
        raise _UsageError(f"--spawn: no rerun viewer beside {sys.executable} nor on PATH; "
                          "install rerun-sdk, or run without --spawn and open recording.rrd later")
    return viewer


def _run_one(exp, args, out_dir: Path):
    formats = _formats(getattr(args, "format", "png"))
    t0 = time.perf_counter()
    with provenance.Progress(exp.id, quiet=getattr(args, "quiet", False)) as progress:
        progress.stage("checking the parameters")
        result, paths, folder = _run_checked(exp, args, out_dir, formats, progress)
    # one run: the process's whole wall time (start-up and imports included); in `run all`, this one's
    wall = provenance.process_wall_s() if getattr(args, "id", "") != "all" else time.perf_counter() - t0
    print(f"{exp.id}: {len(paths)} files in {folder.out} ({wall:.1f} s wall, "
          f"{result.summary.get('wall_time_s', 0.0):.1f} s computing)")
    return result


def _run_checked(exp, args, out_dir: Path, formats, progress):
    given = _model_parameters_file(getattr(args, "model_parameters", None))
    given.update(_parse_overrides(args.set))                       # --set wins over --model-parameters
    for name in ("workers", "scheduler"):                          # parallel evaluation (cell-design)
        value = getattr(args, name, None)
        if value is not None:
            if name not in exp.params:
                raise _UsageError(f"--{name}: {exp.id} has no parallel evaluation")
            given[name] = value
    if getattr(args, "workers", None) is not None and getattr(args, "scheduler", None) is not None:
        raise _UsageError("--workers sizes the local pool, which --scheduler replaces: give one of them")
    if getattr(args, "scheduler", None) is not None:
        given["scheduler"] = scheduler.check_address(args.scheduler)
    if getattr(args, "yes", False):                                # a size guard lifted (cell-design)
        if "max_evaluations" not in exp.params:
            raise _UsageError(f"--yes: {exp.id} has no size limit to lift")
        given["max_evaluations"] = 0
    params = exp.resolve(args.quick, given)                        # every value checked first
    exp.load_runner()
    viewer = _viewer(args)
    with rundir.OutputFolder(out_dir) as folder:                   # --out usable and ours
        t0 = time.perf_counter()
        progress.stage("computing" + (" (quick)" if args.quick else ""))
        try:
            result = exp.call(params, args.quick)
        except SimulationDiverged as exc:
            res = outcome.failure_result(exp.id, exc, "diverged", params, time.perf_counter() - t0)
            kept = _keep(folder, res)
            where = f"partial results (complete: false) in {folder.out}" if kept else f"{folder.out} unchanged"
            raise _RunEnded(EXIT_FAILED, f"{exp.id}: simulation failed: {_one_line(exc)}; {where}") from None
        except KeyboardInterrupt as exc:
            code = _interrupt_code(exc)
            res = outcome.failure_result(exp.id, exc, "interrupted", params, time.perf_counter() - t0)
            kept = _keep(folder, res)
            where = f"partial results (complete: false) in {folder.out}" if kept else f"{folder.out} unchanged"
            raise _RunEnded(code, f"{exp.id}: interrupted ({'SIGTERM' if code == EXIT_SIGTERM else 'SIGINT'}); "
                                  f"{where}") from None
        except PammorphError:
            raise
        except Exception as exc:  # noqa: BLE001 - a bug: one line, and the work so far is kept
            if os.environ.get("PAMMORPH_TRACEBACK"):
                import traceback
                traceback.print_exc()
            res = outcome.failure_result(exp.id, exc, "error", params, time.perf_counter() - t0)
            kept = _keep(folder, res)
            where = f"summary (complete: false) in {folder.out}" if kept else f"{folder.out} unchanged"
            raise _RunEnded(EXIT_ERROR, f"{exp.id}: internal error {type(exc).__name__}: {_one_line(exc)}; "
                                        f"{where} (PAMMORPH_TRACEBACK=1 shows the traceback)") from None
        wall = time.perf_counter() - t0
        result.summary.setdefault("wall_time_s", wall)
        result.summary["complete"] = True
        result.summary["provenance"] = provenance.provenance(params, args.quick)
        try:
            paths = recording.write_all(result, folder.tmp, formats=formats, stage=progress.stage)
            for name, child in getattr(result, "children", {}).items():   # results of their own
                child.summary.setdefault("complete", True)
                paths += recording.write_all(child, folder.tmp / name, formats=formats)
            folder.commit()
        except KeyboardInterrupt as exc:
            raise _RunEnded(_interrupt_code(exc), f"{exp.id}: interrupted while writing; "
                                                  f"{folder.out} unchanged") from None
        except OSError as exc:   # a full disk, a vanished folder: the previous result stays
            raise _RunEnded(EXIT_ERROR, f"{exp.id}: cannot write the results ({exc.strerror or exc}"
                                        f"{': ' + os.path.basename(exc.filename) if exc.filename else ''}); "
                                        f"{folder.out} unchanged") from None
    if viewer is not None:                                         # the results are on disk first
        recording.open_viewer(viewer, folder.out / "recording.rrd")
    return result, paths, folder


class _SigtermAsInterrupt:
    """SIGTERM raises :class:`Terminated` (a KeyboardInterrupt) while the CLI runs."""

    def __enter__(self):
        import signal
        import threading
        self._old = None
        if threading.current_thread() is threading.main_thread():
            def handler(signum, frame):
                raise Terminated("SIGTERM")
            self._old = signal.signal(signal.SIGTERM, handler)
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            import signal
            signal.signal(signal.SIGTERM, self._old)


def main(argv=None) -> int:
    os.environ.setdefault("MUJOCO_GL", "disable")
    with _SigtermAsInterrupt():
        try:
            return _main(argv)
        except _UsageError as exc:
            print(f"pammorph: {_one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
        except _RunEnded as exc:
            print(f"pammorph: {exc}", file=sys.stderr)
            return exc.code
        except PammorphError as exc:
            print(f"pammorph: {_one_line(exc)}", file=sys.stderr)
            return getattr(exc, "exit_status", EXIT_USAGE)
        except BrokenPipeError:   # the reader went away (| head): nothing more to say
            with contextlib.suppress(OSError):
                sys.stdout = open(os.devnull, "w")
            return EXIT_OK
        except KeyboardInterrupt as exc:
            code = _interrupt_code(exc)
            print(f"pammorph: interrupted ({'SIGTERM' if code == EXIT_SIGTERM else 'SIGINT'})", file=sys.stderr)
            return code
        except Exception as exc:  # noqa: BLE001 - never a traceback for the user
            if os.environ.get("PAMMORPH_TRACEBACK"):
                raise
            print(f"pammorph: internal error {type(exc).__name__}: {_one_line(exc)} "
                  "(PAMMORPH_TRACEBACK=1 shows the traceback)", file=sys.stderr)
            return EXIT_ERROR


def _run_help(argv) -> bool:
    """``pammorph run ID --help``: the options, then the experiment's parameters."""
    if len(argv) < 2 or argv[0] != "run" or not any(a in ("-h", "--help") for a in argv):
        return False
    ids = [a for a in argv[1:] if not a.startswith("-")]
    if not ids or ids[0] == "all":
        return False
    from pammorph_mj import describe, experiments   # the catalogue: see _main
    exp = experiments.get(ids[0])
    parser = _parser()
    run = next(a for a in parser._subparsers._group_actions[0].choices.values() if a.prog.endswith(" run"))
    print(run.format_help())
    print(describe.show(exp))
    return True


def _main(argv) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if _run_help(argv):
        return EXIT_OK
    args = _parser().parse_args(argv)
    if args.command == "compare":
        return compare.main_compare(args)
    if args.command == "view":
        return viewer.view(args.model, args.skin_pressure_kpa, skin=args.skin)
    if args.command == "sweep":
        return sweep.main_sweep(args)
    if args.command == "models":
        from pammorph_mj import model_files   # every model builder (~2.5 s): for this command only
        return model_files.main(check=args.check)
    # the catalogue (schemas, PAM table tops, scipy; ~0.6 s): only the commands that read it load it
    from pammorph_mj import experiments
    if args.command == "list":
        cat = list(experiments.catalogue(include_broken=True).values())
        wid = max([len(e.id) for e in cat] + [2])
        wth = max([len(e.thesis) for e in cat if e.broken is None] + [6])
        print(f"{'id':{wid}s}  {'thesis':{wth}s}  what")
        for exp in cat:
            if exp.broken is not None:
                print(f"{exp.id:{wid}s}  BROKEN: {_one_line(exp.broken)}")
            else:
                print(f"{exp.id:{wid}s}  {exp.thesis:{wth}s}  {exp.title}")
        return EXIT_OK
    if args.command == "show":
        from pammorph_mj import describe   # reads the schemas: with the catalogue
        print(describe.show(experiments.get(args.id)))
        return EXIT_OK
    if args.id == "all":
        base = args.out or Path("runs")
        t0 = time.perf_counter()
        failed = []
        browse = blueprints.ReportRecording(base / blueprints.REPORT_RRD)  # every experiment, one tab each
        try:
            for exp in experiments.catalogue().values():
                try:
                    browse.add(_run_one(exp, args, base / exp.id))
                except _RunEnded as exc:
                    if exc.code in (EXIT_SIGINT, EXIT_SIGTERM):
                        raise
                    print(f"pammorph: {exc}", file=sys.stderr)
                    failed.append((exp.id, exc.code))
        finally:
            browse.close()
        print(f"all: {time.perf_counter() - t0:.1f} s; report: {report.write_report(experiments.catalogue(), base)}, "
              f"{browse.path}")
        if failed:
            print(f"pammorph: {len(failed)} experiments did not finish: {', '.join(i for i, _ in failed)}",
                  file=sys.stderr)
            return max(code for _, code in failed)
        return EXIT_OK
    exp = experiments.get(args.id)
    _run_one(exp, args, args.out or Path("runs") / exp.id)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
