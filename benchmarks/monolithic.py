"""The yardstick for the in-process backend: the same block math as one plain loop.

The blocks' Python objects (``blocks.registry``) are called directly, no master, no
units, no plan: per step the sources' and plants' outputs, the controllers in
leader-before-follower order with their inputs set from those outputs, a row of every
output recorded (as the master records), the plants' inputs set, every block stepped.
The wiring is read once from the network's connections; the loop itself is what one
would write by hand for the wedge.

    python benchmarks/monolithic.py                 # 160 s wedge: in-process vs this loop
    python benchmarks/monolithic.py --stop 40 --repeat 5

Two loops: ``monolithic`` reads the wiring of any formation of built-in blocks;
``wedge_by_hand`` is the paper's wedge written out block by block (tuples
concatenated, nothing looked up), the tighter of the two and the yardstick of the
target. It checks that both loops' rows equal the in-process backend's to 1e-12 and
prints the ratios (target: in-process within 1.3 x of the loop by hand).
"""
from __future__ import annotations

import argparse
import itertools
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def monolithic(net):
    """``(columns, rows)`` of ``net`` (a formation network of built-in blocks) run by a
    plain loop over its blocks."""
    from blocks import registry
    names = list(net.blocks)
    blocks = {n: registry.get(b.fmu)(name=n, **b.parameters) for n, b in net.blocks.items()}
    exp = net.experiment
    for b in blocks.values():
        b.initialize(exp.start)
    out_index = {n: {o.name: k for k, o in enumerate(type(b).OUTPUTS)} for n, b in blocks.items()}
    source = {}
    for c in net.connections:
        si, sv = c.src.split(".", 1)
        source[c.dst] = (si, out_index[si][sv])
    ft = [n for n in names if any(o.depends for o in type(blocks[n]).OUTPUTS)]
    static = [n for n in names if n not in ft]
    # controllers: the leader's before its followers' (the formation tree, breadth first)
    from orchestrator.formation.roles import formation_of
    f = formation_of(net)
    robot_order, frontier = [f.leader], [f.leader]
    while frontier:
        frontier = [r for r in f.followers if f.followers[r] in frontier]
        robot_order += frontier
    ft.sort(key=lambda n: robot_order.index(n[:-len("_ctrl")]))

    def wires(n):
        b = blocks[n]
        return [source.get(f"{n}.{i.name}", (None, getattr(b, i.name))) for i in type(b).INPUTS]
    ctrl_wires = [(blocks[n], n, wires(n)) for n in ft]
    plant_wires = [(blocks[n], wires(n)) for n in static if type(blocks[n]).INPUTS]
    everything = [blocks[n] for n in names]
    columns = [f"{n}.{o.name}" for n in names for o in type(blocks[n]).OUTPUTS]
    n_steps = exp.steps()
    rows = np.empty((n_steps + 1, len(columns) + 1))
    outs = {}
    chain = itertools.chain.from_iterable
    t0, h = exp.start, exp.step
    for k in range(n_steps + 1):
        t = t0 + k * h
        for n in static:
            outs[n] = blocks[n].outputs()
        for b, n, w in ctrl_wires:
            b.set_inputs([outs[s][i] if s is not None else i for s, i in w])
            outs[n] = b.outputs()
        row = rows[k]
        row[0] = t
        row[1:] = tuple(chain(outs[n] for n in names))
        if k == n_steps:
            break
        for b, w in plant_wires:
            b.set_inputs([outs[s][i] if s is not None else i for s, i in w])
        dt = (t0 + (k + 1) * h) - t        # t_k+1 - t_k, as every master steps
        for b in everything:
            b.step(t, dt)
    return columns, rows


def wedge_by_hand(net):
    """``(columns, rows)`` of the paper's wedge written out by hand, block by block: the
    tightest loop over the same objects (tuples concatenated, no lookups)."""
    from blocks import registry
    b = {n: registry.get(s.fmu)(name=n, **s.parameters) for n, s in net.blocks.items()}
    exp = net.experiment
    for blk in b.values():
        blk.initialize(exp.start)
    ref, dist, i, j, k, l = (b[n] for n in ("reference", "disturbance", "i", "j", "k", "l"))
    ci, cj, ck, cl = (b[f"{n}_ctrl"] for n in "ijkl")
    names = list(net.blocks)
    assert names == ["reference", "disturbance", "i", "j", "k", "l",
                     "i_ctrl", "j_ctrl", "k_ctrl", "l_ctrl"], "not the wedge"
    columns = [f"{n}.{o.name}" for n in names for o in type(b[n]).OUTPUTS]
    n_steps = exp.steps()
    rows = np.empty((n_steps + 1, len(columns) + 1))
    every = list(b.values())
    zero = (0.0, 0.0, 0.0)
    t0, h = exp.start, exp.step
    for step in range(n_steps + 1):
        t = t0 + step * h
        r, d, qi, qj, qk, ql = (ref.outputs(), dist.outputs(), i.outputs(), j.outputs(),
                                k.outputs(), l.outputs())
        ci.set_inputs(r + qi)
        oi = ci.outputs()
        cj.set_inputs(qi + oi[:2] + qj)
        oj = cj.outputs()
        ck.set_inputs(qi + oi[:2] + qk)
        ok = ck.outputs()
        cl.set_inputs(qk + ok[:2] + ql)
        ol = cl.outputs()
        row = rows[step]
        row[0] = t
        row[1:] = r + d + qi + qj + qk + ql + oi + oj + ok + ol
        if step == n_steps:
            break
        rho = d[0]
        i.set_inputs(oi[:2] + (rho,) + zero)
        j.set_inputs(oj[:2] + (rho,) + zero)
        k.set_inputs(ok[:2] + (rho,) + zero)
        l.set_inputs(ol[:2] + (rho,) + zero)
        dt = (t0 + (step + 1) * h) - t     # t_k+1 - t_k, as every master steps
        for blk in every:
            blk.step(t, dt)
    return columns, rows


def measure(stop: float, repeat: int) -> dict:
    from orchestrator.formation.builder import preset
    from orchestrator.running.master import simulate
    mono, hand, inproc, loop = [], [], [], []
    for _ in range(repeat):            # interleaved, medians: the machine is shared
        net = preset("disturbed", "afsbsmc")
        net.experiment.stop = stop
        t = time.perf_counter()
        cols, rows = monolithic(net)
        mono.append(time.perf_counter() - t)
        t = time.perf_counter()
        hcols, hrows = wedge_by_hand(net)
        hand.append(time.perf_counter() - t)
        assert hcols == cols and float(np.max(np.abs(hrows - rows))) <= 1e-12
        t = time.perf_counter()
        r = simulate(net, backend="inprocess")
        inproc.append(time.perf_counter() - t)
        loop.append(r.loop_s)
        assert cols == r.columns
        diff = float(np.max(np.abs(r.rows - rows)))
        assert diff <= 1e-12, f"in-process and monolithic differ by {diff}"
    m, i, lp = statistics.median(mono), statistics.median(inproc), statistics.median(loop)
    hm = statistics.median(hand)
    return {"stop_s": stop, "repeat": repeat, "monolithic_s": m, "by_hand_s": hm,
            "inprocess_s": i, "inprocess_loop_s": lp, "inprocess_over_monolithic": i / m,
            "inprocess_over_by_hand": i / hm, "loop_over_by_hand": lp / hm,
            "max_abs_diff": diff, "target": 1.3, "met": i / hm <= 1.3}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop", type=float, default=160.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    res = measure(args.stop, args.repeat)
    import os
    res["load_average"] = os.getloadavg()
    print(f"{args.stop:g} s wedge: by hand {res['by_hand_s']:.2f} s, generic loop "
          f"{res['monolithic_s']:.2f} s, in-process {res['inprocess_s']:.2f} s (stepping "
          f"loop {res['inprocess_loop_s']:.2f} s): in-process / by hand "
          f"{res['inprocess_over_by_hand']:.2f} x (target <= 1.3: "
          f"{'met' if res['met'] else 'NOT met'}), / generic loop "
          f"{res['inprocess_over_monolithic']:.2f} x; rows equal to "
          f"{res['max_abs_diff']:.1e}; load {res['load_average'][0]:.2f}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
