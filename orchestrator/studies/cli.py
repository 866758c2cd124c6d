"""The ``study`` sub-command's options and what it does with them (the CLI module holds
only the hook, so its other sub-commands stay apart)."""
from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_arguments", "run_from_args", "study_from_args", "default_out",
           "BUILTIN_STUDIES"]

STUDIES_DIR = Path(__file__).resolve().parent / "builtin"

#: the built-in studies (docs/studies.md), by name -> file
BUILTIN_STUDIES = {p.stem: p for p in sorted(STUDIES_DIR.glob("*.toml"))}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("study", nargs="?", metavar="STUDY_OR_BASE",
                   help="a study file (.toml with a [study] table), a built-in study ("
                        + ", ".join(BUILTIN_STUDIES) + "), or the base network for the "
                        "shorthand: a preset, a .toml or an .ssp. Omit it with --resume "
                        "to continue the study kept in --out")
    p.add_argument("--controller", metavar="A,B",
                   help="controllers to compare (a factor), e.g. sbsmc,afsbsmc, or all")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="a grid factor (repeatable); NAME is INSTANCE.PARAM as --set takes "
                        "it, or DIST.pulse, ROBOT.dx0/dy0/dtheta0, followers.PARAM")
    p.add_argument("--linspace", action="append", default=[], metavar="NAME=LO:HI:N",
                   help="a grid factor of N equally spaced values (repeatable)")
    p.add_argument("--random", action="append", default=[],
                   metavar="NAME=normal(MU,SIGMA)|uniform(LO,HI)",
                   help="a random factor, drawn --samples times (repeatable)")
    p.add_argument("--samples", type=int, default=None,
                   help="draws of the random factors (default 10 with random factors)")
    p.add_argument("--seed", type=int, default=None, help="seed of the draws (default 0)")
    p.add_argument("--stop", "--stop-time", dest="stop", type=float, help="stop time [s]")
    p.add_argument("--step", "--step-size", dest="step", type=float,
                   help="communication step [s]")
    p.add_argument("--backend", choices=["fmu", "inprocess"], default=None,
                   help="fmu (default) or inprocess")
    p.add_argument("--on-limit", choices=["stop", "flag"], default=None,
                   help="a run passing a bound or lifting the b = 0 guard: stop it there, a "
                        "failed row (default), or flag it and go on (the flags column)")
    p.add_argument("--name", default=None,
                   help="the study's name (default: from BASE); its folder under results/ "
                        "is the name made safe as run makes a network's name safe")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="an existing Dask scheduler, e.g. tcp://HOST:8786 (started with "
                        "`dask scheduler`, workers with `dask worker ADDRESS`)")
    p.add_argument("--out", "--output-dir", dest="out", default=None,
                   help="output folder (default results/study-NAME; locked while the study "
                        "runs)")
    p.add_argument("--resume", action="store_true",
                   help="continue the study in --out: skip the runs in its table")
    p.add_argument("--force", action="store_true",
                   help="start again in a non-empty --out (its table is deleted)")
    p.add_argument("--keep-rows", action="store_true",
                   help="also write each run's time series to OUT/rows/run-NNNNN.csv")
    p.add_argument("--no-plots", action="store_true", help="write the table only")
    p.add_argument("--fmu-dir", type=Path, default=None,
                   help="folder of built FMUs (default: build them into the user's cache, "
                        "~/.cache/formation-cosim/)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def _shorthand_used(args) -> bool:
    return bool(args.controller or args.grid or args.linspace or args.random)


def study_from_args(args):
    """The study the command line describes, or None (``--resume`` without one)."""
    from .spec import (CONTROLLER, Factor, StudyError, controller_choice, is_study_file,
                       load_study, parse_grid, parse_linspace, parse_random, resolve_base)
    target = args.study
    if target is None:
        if not args.resume:
            raise StudyError("study: give a study file, a built-in study or a base network "
                             "(or --resume --out DIR)")
        if _shorthand_used(args):
            raise StudyError("study --resume without a study: the factors are in the kept "
                             "study.toml; give the study or base network to change them")
        if not any(getattr(args, key) is not None for key in _OVERRIDES):
            return None
        # the options typed go onto the kept study: --resume compares, never drops them
        from .engine import STUDY_FILE
        kept = Path(args.out or ".") / STUDY_FILE
        if not args.out or not kept.is_file():
            return None
        study = load_study(kept)
        _override(study, args)
        return study
    if target in BUILTIN_STUDIES or is_study_file(target):
        if _shorthand_used(args):
            raise StudyError(f"study {target}: the factors are in the study file; "
                             "--controller, --grid, --linspace and --random go with a base "
                             "network")
        study = load_study(BUILTIN_STUDIES.get(target, target))
    else:
        from .spec import Study
        study = Study(base=resolve_base(target, Path.cwd(), "study"),
                      name=Path(target).stem if target.endswith((".toml", ".ssp")) else target)
        if args.controller:
            study.factors.append(Factor(CONTROLLER, controller_choice(
                args.controller.split(","), f"--controller {args.controller}")))
        study.factors += [parse_grid(t) for t in args.grid]
        study.factors += [parse_linspace(t) for t in args.linspace]
        study.factors += [parse_random(t) for t in args.random]
        if study.randoms:
            study.samples = 10
    _override(study, args)
    return study


#: the options that set a key of the study
_OVERRIDES = ("stop", "step", "backend", "seed", "samples", "name", "on_limit")


def _override(study, args) -> None:
    for key in _OVERRIDES:
        value = getattr(args, key)
        if value is not None:
            setattr(study, key, value)
    study.validate("study")


def default_out(study, root: Path = Path("results")) -> Path:
    """``results/study-NAME``, the name made safe as ``run`` makes a network's
    (``batch.engine.safe_name``): no name leaves ``results/``."""
    from ..batch.engine import safe_name
    return root / f"study-{safe_name(study.name, 'study')}"


def run_from_args(args) -> int:
    from .engine import run_study
    study = study_from_args(args)
    if args.out:
        out = Path(args.out)
    elif study is not None:
        out = default_out(study)
    else:
        from .spec import StudyError
        raise StudyError("--resume needs --out DIR: the folder of the study to continue")
    o = run_study(study, out, workers=args.workers, scheduler=args.scheduler,
                  resume=args.resume, force=args.force, keep_rows=args.keep_rows,
                  quiet=args.quiet, fmu_dir=args.fmu_dir, plots=not args.no_plots)
    from .table import TABLE_CSV, TABLE_PARQUET
    print(f"{o.total} runs ({o.skipped} from the table, {o.done} run now, {o.failed} failed) "
          f"in {o.wall_s:.1f} s -> {o.out / TABLE_PARQUET}, {o.out / TABLE_CSV}")
    for f in o.figures:
        print(f"  figure: {f}")
    return 0
