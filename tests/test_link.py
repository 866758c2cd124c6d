"""The communication link: exact delay, dropout rate, seeded noise, no feed-through."""
import math

import numpy as np
import pytest

from blocks import ParameterError
from controllers.link import CHANNELS, InstantLink, Link
from orchestrator.fmi.units import FmuCache
from orchestrator.formation.files import load_preset
from orchestrator.networks.network import Network
from orchestrator.running.master import interfaces_of, plan, simulate


def source_and_link(block, stop=20.0, ramp=False, **params):
    """The reference trajectory sent through one link, nothing else; with ``ramp``, a
    robot coasting at 1 m/s along x instead (its x grows strictly, never repeats)."""
    net = Network(name="link")
    net.experiment.stop = stop
    if ramp:
        net.add("reference", "WmrDynamicPlant", v0=1.0, c_f=0.0)   # no friction: coasts
    else:
        net.add("reference", "EightTrajectory", period=8.0)
    net.add("link", block, **params)
    for c in CHANNELS:
        net.connect(f"reference.{c}", f"link.{c}_s")
    return net


@pytest.mark.parametrize("n", [1, 2, 7, 40])
def test_a_delay_of_n_steps_shifts_the_signal_by_exactly_n_rows(n):
    r = simulate(source_and_link("Link", delay=n, x0=0.5, theta0=-1.0), backend="inprocess")
    for c in CHANNELS:
        sent, got = r.column(f"reference.{c}"), r.column(f"link.{c}")
        assert np.array_equal(got[n:], sent[:-n]), c
    assert np.all(r.column("link.x")[:n] == 0.5) and np.all(r.column("link.theta")[:n] == -1.0)
    assert np.all(r.column("link.lost") == 0)


def test_delay_zero_is_the_instant_link_and_passes_the_signal_through():
    r = simulate(source_and_link("InstantLink"), backend="inprocess")
    for c in CHANNELS:
        assert np.array_equal(r.column(f"link.{c}"), r.column(f"reference.{c}"))


def test_a_delayed_link_has_no_feed_through_so_the_schedule_keeps_no_hop():
    net = load_preset("delayed-link")
    cache = FmuCache()
    try:
        p = plan(net, interfaces_of(net, fmu_dir=None, cache=cache, backend="inprocess"))
    finally:
        cache.close()
    for f in ("j", "k", "l"):
        assert f"{f}_link" in p.static_units
    assert "link" not in p.describe()
    assert all(not o.depends for o in Link.OUTPUTS)
    assert all(o.depends for o in InstantLink.OUTPUTS if o.name != "lost")


def binomial_bound(n, p, z=4.5):
    """``|k - n p| <= z sqrt(n p (1 - p))``: fails with probability < 1e-5 for z = 4.5."""
    return z * math.sqrt(n * p * (1 - p))


@pytest.mark.parametrize("block,p,seed", [("Link", 0.1, 1), ("Link", 0.35, 8),
                                          ("InstantLink", 0.2, 3)])
def test_measured_dropout_rate_is_p_within_its_binomial_bound(block, p, seed):
    params = dict(p_drop=p, seed=seed) | ({"delay": 1} if block == "Link" else {})
    r = simulate(source_and_link(block, stop=100.0, ramp=True, **params), backend="inprocess")
    lag = 1 if block == "Link" else 0
    sent, got = r.column("reference.x"), r.column("link.x")
    # a packet lost at row k leaves the output of row k + lag at its previous value
    # (x grows at every step, so a repeat is a loss and nothing else)
    assert np.all(np.diff(sent) > 0)
    held = got[1 + lag:] == got[lag:-1]
    n = len(held)
    assert abs(held.sum() - n * p) <= binomial_bound(n, p)
    # the block's own count also holds packet 0 and the one of the last row
    assert 0 <= r.column("link.lost")[-1] - held.sum() <= 2
    # every value received is one that was sent (held or not)
    assert np.all(np.isin(got[lag:], sent))


def test_noise_on_the_received_pose_has_the_set_deviation_and_spares_the_velocities():
    r = simulate(source_and_link("InstantLink", stop=100.0, sigma_xy=0.01, sigma_theta=0.02,
                                 seed=4), backend="inprocess")
    n = len(r.rows)
    for c, sigma in (("x", 0.01), ("y", 0.01), ("theta", 0.02)):
        e = r.column(f"link.{c}") - r.column(f"reference.{c}")
        # sample deviation of n normals: within 5 standard errors sigma / sqrt(2 n)
        assert abs(e.std() - sigma) < 5 * sigma / math.sqrt(2 * n)
        assert abs(e.mean()) < 5 * sigma / math.sqrt(n)
    for c in ("v", "omega"):
        assert np.array_equal(r.column(f"link.{c}"), r.column(f"reference.{c}"))


def test_same_seed_same_run_on_both_backends_and_another_seed_differs(fmu_paths):
    fmu_dir = fmu_paths["WmrPlant"].parent
    net = load_preset("lossy-link")
    net.experiment.stop = 2.0
    a = simulate(net, backend="fmu", fmu_dir=fmu_dir)
    b = simulate(net, backend="inprocess")
    c = simulate(net, backend="inprocess")
    assert np.array_equal(a.rows, b.rows) and np.array_equal(b.rows, c.rows)
    assert a.column("j_link.lost")[-1] > 0
    other = net.copy()
    other.blocks["j_link"].parameters["seed"] = 99.0
    d = simulate(other, backend="inprocess")
    assert not np.array_equal(d.column("j_link.x"), b.column("j_link.x"))
    assert np.array_equal(d.column("k_link.x"), b.column("k_link.x"))


@pytest.mark.parametrize("block,param,value", [("Link", "delay", 0.0), ("Link", "delay", 2.5),
                                               ("InstantLink", "p_drop", 1.0),
                                               ("InstantLink", "seed", -1.0),
                                               ("Link", "sigma_xy", -0.1)])
def test_bad_link_parameters_are_refused_naming_them(block, param, value):
    cls = Link if block == "Link" else InstantLink
    with pytest.raises(ParameterError, match=f"{param} = {value!r}"):
        cls(name="j_link", **{param: value}).initialize(0.0)


@pytest.mark.parametrize("delay", [float("inf"), float("nan"), 2.5, 0.0, 1e300])
def test_a_delay_that_is_not_a_whole_number_of_steps_in_range_is_refused(delay):
    from blocks import ParameterError
    from controllers.link import Link
    with pytest.raises(ParameterError, match="must be a whole number"):
        Link(name="l", delay=delay).initialize(0.0)
