"""``formation-cosim``: build the FMUs, run a network, swap a block, reproduce the paper.

Conventions follow fmpy's and libcosim's ``cosim`` command lines where they fit: one
sub-command per task, the network or FMU as the positional argument, results in an
output folder. Errors print one line naming what and where, with no traceback, and the
exit code is non-zero (2: bad input, 1: a run failed).
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import List, Optional

# Each sub-command imports what it needs inside its function, so that the start-up of
# every command (and --help) loads neither numpy nor the blocks nor the FMI layer.
from blocks.names import did_you_mean

from .errors import NetworkError, OrchestratorError, RunInterrupted, SimulationError
from .formation.load import load_network

__all__ = ["main", "load_network", "parse_set", "parse_value", "parse_swap", "parse_limit"]

log = logging.getLogger("formation_cosim")


def parse_value(text: str):
    """A ``--set`` value: ``true``/``false``, a whole number, a number, or text (in
    quotes, or anything that is not a number). Its type is checked against the
    parameter's when the FMU is known."""
    t = text.strip()
    if t in ("true", "false"):
        return t == "true"
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "\"'":
        return t[1:-1]
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        return text


def parse_set(text: str):
    """``INSTANCE.PARAM=VALUE`` -> ``(instance, param, value)``; the value as
    ``parse_value`` reads it."""
    if not isinstance(text, str) or "=" not in text:
        raise NetworkError(f"--set {text!r}: expected INSTANCE.PARAM=VALUE, for example "
                           "j_ctrl.k1=0.05")
    ref, value = text.split("=", 1)
    if "." not in ref:
        raise NetworkError(f"--set {text!r}: expected INSTANCE.PARAM=VALUE")
    inst, param = ref.strip().split(".", 1)
    if not inst or not param or not value.strip():
        raise NetworkError(f"--set {text!r}: expected INSTANCE.PARAM=VALUE")
    value = parse_value(value)
    if isinstance(value, float):          # 1e400, inf and nan read as floats
        from .networks.network import number
        number(value, f"--set {inst}.{param}")
    return inst, param, value


def parse_limit(text: str):
    """``INSTANCE.OUTPUT=BOUND`` -> ``("instance.output", bound > 0)``."""
    if not isinstance(text, str) or text.count("=") != 1:
        raise NetworkError(f"--limit {text!r}: expected INSTANCE.OUTPUT=BOUND, for example "
                           "j_ctrl.e_L=2.0")
    ref, value = (x.strip() for x in text.split("="))
    from .networks.network import number, split_ref
    inst, var = split_ref(ref, f"--limit {text!r}")
    try:
        bound = float(value)
    except ValueError:
        raise NetworkError(f"--limit {text!r}: {value!r} is not a number") from None
    return f"{inst}.{var}", number(bound, f"--limit {inst}.{var}", positive=True)


def parse_swap(text: str):
    """``INSTANCE=FMU`` -> ``(instance, fmu)``."""
    if not isinstance(text, str) or text.count("=") != 1:
        raise NetworkError(f"--swap {text!r}: expected INSTANCE=FMU, for example j_ctrl=Sbsmc")
    inst, fmu = (s.strip() for s in text.split("="))
    if not inst or not fmu:
        raise NetworkError(f"--swap {text!r}: expected INSTANCE=FMU")
    return inst, fmu


def _apply_options(net, args):
    from .formation.builder import swap
    if getattr(args, "stop", None) is not None:
        net.experiment.stop = args.stop
    if getattr(args, "step", None) is not None:
        net.experiment.step = args.step
    for s in getattr(args, "swap", None) or []:
        inst, fmu = parse_swap(s)
        if fmu.lower().endswith(".fmu") and not Path(fmu).is_absolute():
            fmu = str(Path(fmu).resolve())      # a path on the command line: from here
        print(swap(net, inst, fmu, getattr(args, "fmu_dir", None)).line(), file=sys.stderr)
    for s in getattr(args, "set", None) or []:
        inst, param, value = parse_set(s)
        if inst not in net.blocks:
            raise NetworkError(f"--set {s}: unknown instance {inst!r}; the instances are "
                               f"{', '.join(net.blocks)}{did_you_mean(inst, net.blocks)}")
        net.blocks[inst].parameters[param] = value
    net.check_structure()
    return net


def _progress(quiet: bool, desc: str = ""):
    """``(update(k, n), close())`` for a run's progress on stderr: a bar on a terminal,
    a plain line every few seconds otherwise (``orchestrator.progress``)."""
    if quiet:
        return None, lambda: None
    from .progress import Progress
    bar = Progress(unit="step", desc=desc)
    return (lambda k, n: bar.update(k, n)), bar.close


def cmd_build(args) -> int:
    from blocks import registry
    from fmus.build import build_block, work_out
    out = args.out if args.out is not None else work_out(args.fmi)
    for ref in args.blocks or registry.builtin_names():
        if not registry.is_block_ref(ref):
            raise NetworkError(f"build {ref}: not a block; name a built-in block "
                               f"({', '.join(registry.builtin_names())}), FILE.py:Class or "
                               "package.module:Class")
        print(build_block(ref, out, force=args.force, fmi=args.fmi))
    return 0


def cmd_new(args) -> int:
    from blocks.templates import write_template
    out = write_template(args.kind, args.name, args.out, args.force)
    print(f"wrote {out}; build it with: formation-cosim build {out.as_posix()}:{args.name}")
    return 0


def cmd_compare(args) -> int:
    from .analysis.compare import run_compare
    split = lambda text: [x for x in text.split(",") if x.strip()] if text else None  # noqa: E731
    run_compare(Path(args.out), controllers=split(args.controllers),
                scenarios=split(args.scenarios), stop=args.stop, step=args.step,
                t_settle=args.t_settle, jobs=args.jobs, force=args.force, fmt=args.format,
                quiet=args.quiet)
    return 0


def default_out_dir(net, args, root: Path = Path("results")) -> Path:
    """A fresh folder under ``results/`` for a run without ``--out``: the network's name
    in a safe form (it names the controller for the presets, and ``--controller`` is
    added for files), each ``--swap``'s instance and block (``-j_ctrl-PdFollower``: the
    name says the controller that ran), a short digest of every option that changes the result
    (``--swap``, ``--set``, ``--stop``, ``--step``, ``--backend``, ``--stepping``,
    ``--limit`` ...) when one is given, and ``-2``, ``-3`` ... when that folder holds
    an earlier run. The folder is created here, so two runs never share one."""
    import hashlib
    import json
    from .batch.engine import block_label, safe_name
    name = net.name
    controller = getattr(args, "controller", None)
    if controller and not name.endswith(f"-{controller}"):
        name = f"{name}-{controller}"
    for text in getattr(args, "swap", None) or []:
        inst, ref = parse_swap(text)
        name = f"{name}-{inst}-{block_label(ref)}"
    base = safe_name(name)
    changes = {k: getattr(args, k, None) for k in
               ("swap", "set", "stop", "step", "backend", "stepping", "limit", "on_limit",
                "algebraic_loops", "step_timeout")}
    defaults = {"backend": "fmu", "stepping": "zero-delay", "on_limit": "stop",
                "algebraic_loops": "refuse"}
    changes = {k: v for k, v in changes.items() if v not in (None, [], defaults.get(k))}
    if changes:
        digest = hashlib.sha1(json.dumps(changes, sort_keys=True, default=repr).encode())
        base = f"{base}-{digest.hexdigest()[:6]}"
    root.mkdir(parents=True, exist_ok=True)
    for n in range(1, 10000):
        out = root / (base if n == 1 else f"{base}-{n}")
        try:
            out.mkdir()
            return out
        except FileExistsError:
            if out.is_dir() and not any(out.iterdir()):
                return out
    raise NetworkError(f"{root / base}: 9999 earlier runs of this kind; pass --out")


def _load(args):
    """The network the command names, with ``--start`` (one FMU's start values) and
    the options of ``_apply_options``."""
    from .networks.single_fmu import is_fmu, parse_start
    start = getattr(args, "start", None) or []
    if start and not is_fmu(args.network):
        raise NetworkError(f"--start {start[0]}: --start gives the start values of one "
                           ".fmu; in a network use --set INSTANCE.PARAM=VALUE")
    input_file = getattr(args, "input", None)
    if input_file is not None and not is_fmu(args.network):
        raise NetworkError(f"--input {input_file}: an input file drives the inputs of one "
                           ".fmu; in a network wire a block to them")
    net = load_network(args.network, args.controller, stop=getattr(args, "stop", None),
                       step=getattr(args, "step", None), input_file=input_file)
    for text in start:
        name, value = parse_start(text, parse_value)
        next(iter(net.blocks.values())).parameters[name] = value
    return _apply_options(net, args)


def cmd_run(args) -> int:
    from .running.job import OutputOptions, run_into
    from .running.master import RunOptions
    from .analysis.plots import FORMATION_FILE, formation_info, formation_json
    net = _load(args)
    limits = dict(parse_limit(x) for x in args.limit or [])
    opts = RunOptions(backend=args.backend, fmu_dir=args.fmu_dir,
                      algebraic_loops=net.run_choice("algebraic_loops",
                                                     args.algebraic_loops, "refuse"),
                      step_timeout=args.step_timeout,
                      stepping=net.run_choice("stepping", args.stepping, "zero-delay"),
                      limits=limits, on_limit=args.on_limit, isolate=args.isolate)
    opts.check()
    output = OutputOptions(variables=args.output_variables or [], record=args.record,
                           interval=args.output_interval, fmt=args.format,
                           max_rows=args.max_rows)
    out = Path(args.out) if args.out else default_out_dir(net, args)
    info = formation_info(net)
    extra = {FORMATION_FILE: formation_json(info)} if info is not None else {}
    update, close = _progress(args.quiet, net.name)
    opts.progress = update
    try:
        result, s, error = run_into(net, out, force=args.force,
                                    options=opts, output=output, files=extra)
    finally:
        close()
    if error is not None:
        print(f"kept {s['rows']} rows computed before the run ended in "
              f"{out / s['results']}", file=sys.stderr)
        raise error
    print(f"{net.name}: {result.steps} steps in {result.wall_s:.2f} s ({args.backend}) -> {out}")
    if result.reason:                    # a unit asked to end the simulation early
        print(f"  ended: {result.reason}")
    for flag in s.get("flags", []):
        print(f"  flagged: {flag}")
    if "metrics_missing" in s:
        print(f"  {s['metrics_missing']}")
    if "rms" in s:
        for f, v in s["rms"].items():
            print(f"  rms {f}: L {v['L']:.4f} m, Psi {v['Psi']:.4f} rad")
        print(f"  leader rms {s['leader_rms']:.4f} m")
    if args.plot:
        from .analysis.plots import plot_run
        for path in plot_run(out, fmt=args.plot_format):
            print(f"  figure: {path}")
    return 0


def cmd_plot(args) -> int:
    from .analysis.plots import plot_run
    for path in plot_run(Path(args.run_dir), args.variables, fmt=args.format,
                         show=args.show, out=args.out):
        print(path)
    return 0


def cmd_animate(args) -> int:
    from .analysis.animate import animate_run
    print(animate_run(Path(args.run_dir), args.out, speed=args.speed, fps=args.fps))
    return 0

def cmd_export_ssp(args) -> int:
    from .networks.ssp import export_ssp
    net = _load(args)
    net.algebraic_loops = net.run_choice("algebraic_loops", args.algebraic_loops, None)
    net.stepping = net.run_choice("stepping", args.stepping, None)
    out = export_ssp(net, Path(args.out), fmu_dir=args.fmu_dir, force=args.force,
                     unpacked=args.unpacked)
    print(f"{net.name}: {len(net.blocks)} components, {len(net.connections)} connections "
          f"-> {out}")
    return 0


def cmd_export_fmu(args) -> int:
    from .running.export_fmu import export_fmu
    net = _load(args)
    out = export_fmu(net, Path(args.out), inputs=args.fmu_inputs or (),
                     outputs=args.fmu_outputs or (),
                     stepping=net.run_choice("stepping", args.stepping, "zero-delay"),
                     algebraic_loops=net.run_choice("algebraic_loops", args.algebraic_loops,
                                                    "refuse"), fmi=args.fmi)
    print(f"{net.name}: {len(net.blocks)} blocks in one FMI {args.fmi}.0 FMU -> {out}")
    return 0


def cmd_expand(args) -> int:
    from .formation.files import expand
    net = expand(args.formation, Path(args.out), args.controller, args.fmu_dir, args.force)
    print(f"{net.name}: {len(net.blocks)} blocks, {len(net.connections)} connections "
          f"-> {args.out}")
    return 0


def cmd_info(args) -> int:
    from .running.inspect import fmu_info_lines, network_info_lines
    target = args.target
    from blocks import registry
    if target.lower().endswith(".fmu") or registry.is_block_ref(target):
        lines = fmu_info_lines(target, args.fmu_dir)
    else:
        net = load_network(target)
        lines = network_info_lines(net, args.fmu_dir, net.run_choice(
            "algebraic_loops", args.algebraic_loops, "refuse"),
            net.run_choice("stepping", None, "zero-delay"))
    print("\n".join(lines))
    return 0


def cmd_validate(args) -> int:
    from .running.inspect import validate
    net = load_network(args.network)
    warnings, line = validate(net, args.fmu_dir, net.run_choice(
        "algebraic_loops", args.algebraic_loops, "refuse"))
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(f"{args.network}: {line}")
    return 0


def cmd_paper(args) -> int:
    from .analysis.paper import run_paper
    run_paper(Path(args.out), stop=args.stop, step=args.step, force=args.force,
              t_settle=args.t_settle, fmt=args.format, backend=args.backend,
              jobs=args.jobs, quiet=args.quiet, record=args.record,
              animation=args.animation, fmi=args.fmi)
    return 0


def cmd_study(args) -> int:
    from .studies.cli import run_from_args
    return run_from_args(args)


def _builtin():
    from .fmi.units import BUILTIN_BLOCKS
    return BUILTIN_BLOCKS


PRESETS_HELP = ("Presets: kinematic (the paper's wedge of four robots on an eight, no "
                "disturbance), disturbed (the same with the three-pulse reading of the "
                "paper's eq. 45 on every robot), disturbed-as-printed (eq. 45 as printed, "
                "settling at -0.65 m/s: a stress case); their choices are in "
                "docs/scenario.md. Beyond the paper (docs/beyond.md): v6 (six robots in "
                "a V), dynamic and dynamic-saturated (robots with mass, inertia and "
                "motors), delayed-link and lossy-link (communication between robots), "
                "obstacles. Each is a formation file shipped with the package.")
BACKEND_HELP = ("fmu (default): every block as an FMU through fmpy; inprocess: the same "
                "blocks as plain Python objects, no FMI (the cross-check, and faster)")
LOOPS_HELP = ("what to do with an algebraic loop (a cycle of feed-through outputs): "
              "refuse it or iterate it to a fixed point at each step (default: what the "
              "network's file says, else refuse)")
STEPPING_HELP = ("zero-delay: every unit's outputs at t_k in feed-through order, no delay "
                 "(docs/math.md, discrete-time semantics). jacobi: step all, then "
                 "transfer values, as libcosim does; jacobi-zero-start: as fmpy's "
                 "simulate_ssp does (inputs 0.0 in the first step). Default: what the "
                 "network's file says (an SSD exported with --stepping, an OSP structure's "
                 "fixedStep algorithm: jacobi), else zero-delay")

FMU_DIR_HELP = ("folder of built FMUs (default: build them into the user's cache, "
                "~/.cache/formation-cosim/)")


def controller_option(p) -> None:
    """``--controller``, as ``run``, ``expand`` and the other commands of a formation
    take it (``registry.controller_ref``)."""
    from blocks import registry
    p.add_argument("--controller", metavar="CONTROLLER",
                   help="the followers' controller block: "
                        f"{', '.join(registry.controller_keys())} (sbsmc: sign "
                        "switching; afsbsmc: adaptive fuzzy switching, the presets' "
                        "default) or a block reference (FILE.py:Class, "
                        "package.module:Class)")


def run_choices(p, said: str = "") -> None:
    """``--algebraic-loops`` and ``--stepping``, whose defaults are the network's own
    (``Network.run_choice``)."""
    p.add_argument("--algebraic-loops", choices=["refuse", "iterate"], default=None,
                   help=said + LOOPS_HELP)
    p.add_argument("--stepping", choices=["zero-delay", "jacobi", "jacobi-zero-start"],
                   default=None, help=said + STEPPING_HELP)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("formation-cosim")
    except PackageNotFoundError:
        return "unknown (not installed)"


class Parser(argparse.ArgumentParser):
    """argparse's parser, whose refusal of a command, an option or a choice ends in the
    closest name (``blocks.names``): ``rn`` -> ``run``, ``--stpo`` -> ``--stop``."""

    def _check_value(self, action, value):
        if action.choices is not None and value not in action.choices:
            choices = ", ".join(map(repr, action.choices))
            raise argparse.ArgumentError(action, f"invalid choice: {value!r} (choose from "
                                         f"{choices}){did_you_mean(value, action.choices)}")

    def parse_args(self, args=None, namespace=None):
        args, extras = self.parse_known_args(args, namespace)
        if extras:
            options = list(self._option_string_actions)
            command = getattr(args, "command", None)
            for action in self._actions:
                if action.dest == "command" and isinstance(action.choices, dict) \
                        and command in action.choices:
                    options += list(action.choices[command]._option_string_actions)
            hint = next((h for h in (did_you_mean(x.split("=")[0], options)
                                      for x in extras if x.startswith("--")) if h), "")
            self.error(f"unrecognized arguments: {' '.join(extras)}{hint}")
        return args


def build_parser() -> argparse.ArgumentParser:
    from controllers import paper      # the paper's experiment (about 13 ms, with numpy)
    ap = Parser(prog="formation-cosim", description=__doc__.split("\n\n")[0],
                epilog=PRESETS_HELP + " Results go to results/ under "
                "the current folder unless --out says otherwise; the "
                "documentation is in docs/ (math.md, scenario.md, "
                "networks.md ...).")
    ap.add_argument("-v", "--verbose", action="store_true", help="log FMU messages and steps")
    ap.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = ap.add_subparsers(dest="command", required=True)

    b = sub.add_parser("build", help="build FMUs of blocks (unchanged ones are not rebuilt)")
    b.add_argument("blocks", nargs="*", metavar="BLOCK",
                   help="FILE.py:Class, package.module:Class or a built-in name (default: "
                        "every built-in block)")
    b.add_argument("--out", type=Path, default=None,
                   help="output folder (default: fmus/ of the current folder; in the "
                        "project's own clone, its git-ignored fmus/build/)")
    b.add_argument("--force", action="store_true", help="rebuild even when unchanged")
    b.add_argument("--fmi", choices=["2", "3"], default="2",
                   help="FMI version of the FMUs: 2 (default, pythonfmu) or 3 (pythonfmu3; "
                        "default folder fmus/fmi3/)")
    b.set_defaults(func=cmd_build)

    n = sub.add_parser("new", help="write a commented template of a block to edit")
    n.add_argument("kind", choices=["controller", "plant", "block"],
                   help="controller: the shared controller interface (a formation slot); "
                        "plant: a robot's ports; block: any ports")
    n.add_argument("name", metavar="NAME", help="the class name, e.g. PFollower")
    n.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="the .py file to write (default: name_in_snake_case.py here)")
    n.add_argument("--force", action="store_true", help="overwrite an existing file")
    n.set_defaults(func=cmd_new)

    c = sub.add_parser("compare", help="every controller in every scenario through FMUs")
    c.add_argument("--controllers", metavar="A,B,...",
                   help="controllers: built-in keys, FILE.py:Class, package.module:Class "
                        "(default: every registered controller)")
    c.add_argument("--scenarios", metavar="S,...", help="default kinematic,disturbed")
    c.add_argument("--stop", type=float, default=paper.STOP,
                   help=f"stop time [s] (default {paper.STOP:g})")
    c.add_argument("--step", type=float, default=paper.STEP,
                   help=f"step [s] (default {paper.STEP:g})")
    c.add_argument("--t-settle", type=float, default=paper.T_SETTLE,
                   help="start of the chattering window [s]")
    c.add_argument("--out", default="results/compare", help="output folder")
    c.add_argument("--format", choices=["png", "svg", "pdf"], default="png",
                   help="format of the trade-off figure (default png)")
    c.add_argument("--jobs", type=int, default=None, help="parallel processes (default: cores)")
    c.add_argument("--force", action="store_true", help="overwrite a non-empty output folder")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")
    c.set_defaults(func=cmd_compare)

    def common(p, out=True):
        # fmpy's names (--stop-time, --step-size) work too
        p.add_argument("--stop", "--stop-time", dest="stop", type=float, help="stop time [s]")
        p.add_argument("--step", "--step-size", dest="step", type=float,
                       help="communication step [s]")
        controller_option(p)
        p.add_argument("--swap", action="append", metavar="INSTANCE=FMU",
                       help="replace one block, e.g. j_ctrl=Sbsmc (repeatable)")
        p.add_argument("--set", action="append", metavar="INSTANCE.PARAM=VALUE",
                       help="set one parameter, e.g. j_ctrl.k1=0.05 (repeatable)")
        p.add_argument("--fmu-dir", type=Path, default=None, help=FMU_DIR_HELP)
        p.add_argument("--start", action="append", metavar="NAME=VALUE",
                       help="a parameter's start value when NETWORK is one .fmu, typed "
                            "as the variable, e.g. k=2 (repeatable; fmpy simulate's "
                            "--start-values)")

    r = sub.add_parser("run", help="run a network (a preset, a .toml, an SSP, an OSP "
                       "structure) or one FMU",
                       description="Run a network. " + PRESETS_HELP + " Without --out, "
                       "each run gets a new folder results/NAME[-DIGEST][-N]/ (NAME: "
                       "network and controller, and each --swap's instance and block; DIGEST: a short hash of the options that "
                       "change the result, --swap, --set, --stop ...; N counts repeats).")
    r.add_argument("network", metavar="NETWORK_OR_PRESET",
                   help="a preset (kinematic, disturbed, disturbed-as-printed, v6, dynamic, "
                        "dynamic-saturated, delayed-link, lossy-link, obstacles), a "
                        "formation file, a network .toml, an SSP system (an .ssp, a "
                        "bare .ssd, a folder holding SystemStructure.ssd), an OSP "
                        "OspSystemStructure.xml (or its folder) or one .fmu "
                        "(a network of one: its DefaultExperiment's stop and step unless "
                        "--stop/--step say otherwise, in fmpy simulate's rules where it "
                        "has none; every output recorded)")
    common(r)
    r.add_argument("--input", type=Path, default=None, metavar="FILE.csv",
                   help="inputs of one .fmu from fmpy's input file (a time column, one "
                        "column per input), applied as fmpy simulate applies it: Real "
                        "inputs of continuous variability interpolated linearly at each "
                        "communication point (the value after the event at a repeated "
                        "time), the others held from the last row at or before it, the "
                        "first and last rows held outside the file; an event between two "
                        "points of the grid is refused (fmpy steps to it)")
    r.add_argument("--backend", choices=["fmu", "inprocess"], default="fmu",
                   help=BACKEND_HELP)
    r.add_argument("--out", "--output-dir", dest="out",
                   help="output folder (default: a new results/NAME[-DIGEST][-N]/, see "
                        "above; --output-dir as in libcosim's cosim)")
    r.add_argument("--force", action="store_true",
                   help="write into a non-empty --out folder, replacing its results")
    r.add_argument("--quiet", action="store_true", help="no progress on stderr")
    run_choices(r)
    r.add_argument("--limit", action="append", metavar="INSTANCE.OUTPUT=BOUND",
                   help="stop (or flag) when |output| exceeds BOUND, e.g. j_ctrl.e_L=2 "
                        "(repeatable; each follower's e_L is bound by 10 m by default)")
    r.add_argument("--on-limit", choices=["stop", "flag"], default="stop",
                   help="a bound passed or the b = 0 guard lifted: stop the run there "
                        "(default) or record it in summary.json's flags and go on")
    r.add_argument("--isolate", action="store_true",
                   help="run each FMU in a child process of its own, so that a crash "
                        "inside one (SIGSEGV, abort) ends the run with one line and the "
                        "rows kept; a process that does not load, instantiate and "
                        "initialize its FMU in 60 s, or free it in 10 s, is killed; "
                        "slower (docs/robustness.md)")
    r.add_argument("--record", choices=["reader", "all"], default="reader",
                   help="reader (default): for a formation, what plot, animate and the "
                        "metrics read (the reference, every robot's pose, each "
                        "controller's v, omega, e_L, e_Psi, sliding variables and "
                        "guard_hits), every 10th row, and every row in the 0.5 s zoom "
                        "window from t = 20 s: 3.4 MB for the 160 s wedge; a network without "
                        "a formation records every output. all: every output at every "
                        "row (48 MB for the 160 s wedge). The metrics see every "
                        "row either way")
    r.add_argument("--output-variables", nargs="+", metavar="PATTERN",
                   help="record exactly these outputs: an output's own name, brackets "
                        "and all ('KnuckleBoomCrane.p_Crane.f[1]'), else a glob, e.g. "
                        "'*_ctrl.e_L' 'i.*', at every row (instead of --record; the "
                        "metrics still see every row of the columns they need)")
    r.add_argument("--output-interval", type=int, default=None, metavar="N",
                   help="record every N-th row and the last one (default: 10 for "
                        "--record reader, 1 otherwise); for a formation the zoom "
                        "window's rows are kept whole")
    r.add_argument("--format", choices=["csv", "parquet", "npz"], default="csv",
                   help="results.csv (fmpy's layout, default), results.parquet or "
                        "results.npz (one array per column)")
    r.add_argument("--max-rows", type=int, default=10_000_000, metavar="N",
                   help="refuse a run that would record more rows (default 10000000)")
    r.add_argument("--step-timeout", type=float, default=None,
                   help="per-step wall-clock limit of one FMU [s] (default: none); with "
                        "--isolate it also bounds each get and set, and a hung FMU's "
                        "process is killed")
    r.add_argument("--plot", action="store_true",
                   help="draw the run's figures into its folder afterwards (as "
                        "formation-cosim plot)")
    r.add_argument("--plot-format", choices=["png", "svg", "pdf"], default="png",
                   help="format of the --plot figures (default png)")
    r.set_defaults(func=cmd_run)

    g = sub.add_parser("plot", help="draw the figures of a run folder",
                       description="Draw a run's figures into its folder. Without "
                       "VARIABLE: for a formation, formation.FMT (paths, robots at five "
                       "instants, links, the reference), errors.FMT (e_L, e_Psi per "
                       "follower) and velocities.FMT; for another network, every column "
                       "against time. With VARIABLEs (globs such as '*_ctrl.e_L'): "
                       "variables.FMT, one panel per VARIABLE.")
    g.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by run or paper "
                   "(it holds results.csv, .parquet or .npz)")
    g.add_argument("variables", nargs="*", metavar="VARIABLE",
                   help="columns to draw against time: a column's own name "
                        "(INSTANCE.VARIABLE, brackets and all), else a glob")
    g.add_argument("--format", choices=["png", "svg", "pdf"], default="png",
                   help="image format (default png)")
    g.add_argument("--out", type=Path, default=None,
                   help="folder for the figures (default: RUN_DIR)")
    g.add_argument("--show", action="store_true",
                   help="also open the figures in a window (needs a display)")
    g.set_defaults(func=cmd_plot)

    a = sub.add_parser("animate", help="animate the formation of a run folder",
                       description="Animate a run's formation: robots as oriented "
                       "glyphs with their trails, the links, the reference point, the "
                       "time. GIF through Pillow; MP4 where ffmpeg is installed.")
    a.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by run or paper")
    a.add_argument("--out", type=Path, default=None, metavar="FILE.gif|FILE.mp4",
                   help="the animation file (default RUN_DIR/animation.gif)")
    a.add_argument("--speed", type=float, default=10.0,
                   help="simulated seconds per second of animation (default 10)")
    a.add_argument("--fps", type=float, default=10.0,
                   help="frames per second (default 10)")
    a.set_defaults(func=cmd_animate)

    x = sub.add_parser("export-ssp", help="write a network as an SSP 1.0 archive")
    x.add_argument("network", metavar="NETWORK_OR_PRESET",
                   help="a preset, a formation file, a .toml, an SSP system, an "
                        "OspSystemStructure.xml or an .fmu")
    x.add_argument("out", metavar="OUT.ssp|DIR",
                   help="the archive to write (the FMUs go inside), or with --unpacked "
                        "the folder")
    common(x)
    run_choices(x, "recorded in the SSD's annotation, which run reads back: ")
    x.add_argument("--unpacked", action="store_true",
                   help="write the SSP's files into the folder OUT (SystemStructure.ssd, "
                        "resources/*.fmu) instead of an archive")
    x.add_argument("--force", action="store_true",
                   help="overwrite an existing file (write into a non-empty folder)")
    x.set_defaults(func=cmd_export_ssp)

    xf = sub.add_parser("export-fmu", help="write a network as one co-simulation FMU "
                        "(FMI 2.0, or 3.0) that steps its blocks inside with this master")
    xf.add_argument("network", metavar="NETWORK_OR_PRESET",
                    help="a preset, a formation file, a .toml or an SSP system of "
                         "built-in blocks")
    xf.add_argument("out", metavar="OUT.fmu", help="the FMU to write")
    common(xf)
    run_choices(xf, "inside the FMU: ")
    xf.add_argument("--input", dest="fmu_inputs", action="append",
                    metavar="INSTANCE.VAR",
                    help="an input of a block that becomes an input of the FMU, its wire "
                         "cut (repeatable); the network's unwired inputs always are")
    xf.add_argument("--output", dest="fmu_outputs", action="append",
                    metavar="INSTANCE.VAR",
                    help="an output of the FMU (repeatable; default: what the network's "
                         "annotation suggests, for a formation every robot's pose and "
                         "every follower's e_L, e_Psi)")
    xf.add_argument("--fmi", choices=["2", "3"], default="2",
                    help="the FMI version of the FMU (default 2: FMI 2.0)")
    xf.set_defaults(func=cmd_export_fmu)

    e = sub.add_parser("expand", help="write the network a formation file means (.toml or .ssp)")
    e.add_argument("formation", metavar="FORMATION_OR_PRESET",
                   help="a formation file (.toml with [[robots]]) or a preset name")
    e.add_argument("--out", required=True, metavar="NET.toml|NET.ssp",
                   help="the network file to write: .toml (a network with its blocks and "
                        "wires) or .ssp (an SSP 1.0 archive with the FMUs)")
    controller_option(e)
    e.add_argument("--fmu-dir", type=Path, default=None,
                   help="for .ssp: " + FMU_DIR_HELP)
    e.add_argument("--force", action="store_true", help="overwrite an existing file")
    e.set_defaults(func=cmd_expand)

    i = sub.add_parser("info", help="variables of an FMU, or wires and order of a network")
    i.add_argument("target", metavar="FMU_OR_NETWORK",
                   help="an .fmu, a built-in block (Sbsmc ...), a preset, a .toml, an "
                        "SSP system (.ssp, .ssd, a folder holding SystemStructure.ssd) or "
                        "an OspSystemStructure.xml")
    i.add_argument("--fmu-dir", type=Path, default=None, help=FMU_DIR_HELP)
    i.add_argument("--algebraic-loops", choices=["refuse", "iterate"], default=None,
                   help=LOOPS_HELP)
    i.set_defaults(func=cmd_info)

    v = sub.add_parser("validate", help="validate a network and its FMUs")
    v.add_argument("network", metavar="NETWORK",
                   help="a preset, a .toml, an SSP system (.ssp, .ssd, a folder holding "
                        "SystemStructure.ssd), an OspSystemStructure.xml or an .fmu")
    v.add_argument("--fmu-dir", type=Path, default=None, help=FMU_DIR_HELP)
    v.add_argument("--algebraic-loops", choices=["refuse", "iterate"], default=None,
                   help=LOOPS_HELP)
    v.set_defaults(func=cmd_validate)

    p = sub.add_parser("paper", help="reproduce the paper: 4 runs, tables, figures",
                       description="The paper's section 6: kinematic and disturbed x "
                       "SBSMC and AFSBSMC followers, Tables 2-3 beside the paper's "
                       "(tables.md), Figures 4-9, one animation per scenario, "
                       "summary.json, and each run's folder under runs/.")
    p.add_argument("--out", default="results/paper", help="output folder (default "
                   "results/paper)")
    p.add_argument("--stop", type=float, default=paper.STOP,
                   help=f"stop time [s] (paper: {paper.STOP:g})")
    p.add_argument("--step", type=float, default=paper.STEP,
                   help=f"step [s] (paper: {paper.STEP:g})")
    p.add_argument("--t-settle", type=float, default=paper.T_SETTLE,
                   help=f"start of the chattering window [s] (default {paper.T_SETTLE:g})")
    p.add_argument("--format", choices=["png", "svg", "pdf"], default="png",
                   help="figure format (default png)")
    p.add_argument("--backend", choices=["fmu", "inprocess"], default="fmu",
                   help=BACKEND_HELP)
    p.add_argument("--jobs", type=int, default=None,
                   help="parallel processes (default and at most: the number of cores, "
                        "and at most 4, one per run)")
    p.add_argument("--record", choices=["figures", "all"], default="figures",
                   help="what the runs' CSVs keep: figures (default: what run records "
                        "by default, the columns a reader uses every 10th row and every "
                        "row of the zoom window from --t-settle; about 14 MB in all) or "
                        "all (every output at every step, about 190 MB); the tables are "
                        "computed from every row either way")
    p.add_argument("--animation", choices=["gif", "mp4", "none"], default="gif",
                   help="one animation per scenario, both controllers side by side "
                        "(default gif; mp4 needs ffmpeg)")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty output folder")
    p.add_argument("--quiet", action="store_true", help="no progress and no tables on "
                   "stdout")
    p.add_argument("--fmi", choices=["2", "3"], default="2",
                   help="FMI version of the FMUs the runs use (fmu backend): 2 (default) "
                        "or 3")
    p.set_defaults(func=cmd_paper)

    st = sub.add_parser("study", help="a parameter sweep or Monte Carlo study on Dask "
                        "(docs/studies.md)")
    from .studies.cli import add_arguments as add_study_arguments
    add_study_arguments(st)
    st.set_defaults(func=cmd_study)
    return ap


def main(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except (OrchestratorError, RunInterrupted) as exc:
        print(f"formation-cosim: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("formation-cosim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``info kinematic | head``): stop quietly; the output
        # still buffered would fail again at exit, so point stdout at /dev/null
        import os
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141
    except Exception as exc:  # blocks' own errors (ParameterError ...) are ValueErrors
        from blocks import BlockError
        if isinstance(exc, (BlockError, FileNotFoundError, PermissionError)):
            print(f"formation-cosim: error: {exc}", file=sys.stderr)
            return 2
        raise


def entry() -> None:
    """The ``formation-cosim`` command: ``main``, then the process's end
    (``orchestrator.exit``)."""
    from .exit import end
    end(main())


if __name__ == "__main__":
    entry()
