"""The links pinned against a replay of their random numbers: per packet one uniform
(lost iff ``u < p_drop``), then three standard normals (noise on x, y, theta), drawn
in that order from ``random.Random(seed)``; the delay queue, the hold through losses
and the ``lost`` counter (controllers/link.py)."""
import random

import pytest

from controllers.link import CHANNELS, InstantLink, Link


def draws(seed, n):
    """``[(u, g_x, g_y, g_theta)] * n`` as the link draws them."""
    rng = random.Random(seed)
    return [(rng.random(), rng.gauss(0.0, 1.0), rng.gauss(0.0, 1.0), rng.gauss(0.0, 1.0))
            for _ in range(n)]


def sent(k):
    """What the leader sends at step k: every channel different and moving."""
    return (1.0 + k, -2.0 + 0.5 * k, 0.1 * k, 0.3 + 0.01 * k, -0.2 + 0.02 * k)


def replay(seed, n, p_drop, sxy, sth, delay, start=(0.0,) * 5):
    """Expected ``(received, lost)`` outputs at steps ``0 .. n-1``."""
    d = draws(seed, n + 1)
    packets = []
    for k in range(n):
        u, gx, gy, gt = d[k]
        x, y, th, v, w = sent(k)
        packets.append(None if u < p_drop else
                       (x + sxy * gx, y + sxy * gy, th + sth * gt, v, w))
    out, held, lost = [], tuple(start), 0
    for k in range(n):
        if delay == 0:
            now = packets[k]
            out.append((held if now is None else now, lost + (now is None)))
            lost += now is None
            held = held if now is None else now
        else:
            arrived = packets[k - delay] if k - delay >= 0 else None
            held = held if arrived is None else arrived
            out.append((held, lost + (packets[k] is None)))
            lost += packets[k] is None
    return out


def run(block, n):
    block.initialize(0.0)
    out = []
    for k in range(n):
        block.set_inputs(sent(k))
        o = block.outputs()
        out.append((tuple(o[:5]), o[5]))
        block.step(0.1 * k, 0.1)
    return out


@pytest.mark.parametrize("seed", [0, 5, 12])
def test_instant_link_is_the_replay_of_its_draws(seed):
    link = InstantLink(p_drop=0.4, sigma_xy=0.05, sigma_theta=0.02, seed=seed)
    got = run(link, 30)
    want = replay(seed, 30, 0.4, 0.05, 0.02, 0)
    assert [g[1] for g in got] == [w[1] for w in want]
    for (g, _), (w, _) in zip(got, want):
        assert g == pytest.approx(w, rel=1e-14, abs=1e-15)
    assert 0 < got[-1][1] < 30          # some lost, some not


@pytest.mark.parametrize("delay", [1, 3])
def test_delayed_link_is_the_replay_of_its_draws(delay):
    start = dict(x0=9.0, y0=8.0, theta0=7.0, v0=6.0, omega0=5.0)
    link = Link(delay=delay, p_drop=0.3, sigma_xy=0.1, sigma_theta=0.05, seed=7, **start)
    got = run(link, 30)
    want = replay(7, 30, 0.3, 0.1, 0.05, delay, start=tuple(start.values()))
    assert got[0] == ((9.0, 8.0, 7.0, 6.0, 5.0), want[0][1])
    assert [g[1] for g in got] == [w[1] for w in want]
    for (g, _), (w, _) in zip(got, want):
        assert g == pytest.approx(w, rel=1e-14, abs=1e-15)


def test_a_draw_equal_to_p_drop_keeps_the_packet():
    seed = 4
    u = draws(seed, 1)[0][0]
    for cls in (InstantLink, Link):
        link = cls(p_drop=u, seed=seed)
        link.initialize(0.0)
        link.set_inputs(sent(0))
        assert link.output("lost") == 0.0
    # and just above it, the packet is lost
    link = InstantLink(p_drop=u * (1 + 1e-12), seed=seed)
    link.initialize(0.0)
    link.set_inputs(sent(0))
    assert link.output("lost") == 1.0 and link.outputs()[:5] == (0.0,) * 5


def test_the_seed_chooses_the_draws():
    a = run(InstantLink(sigma_xy=1.0, seed=1), 3)
    b = run(InstantLink(sigma_xy=1.0, seed=1), 3)
    c = run(InstantLink(sigma_xy=1.0, seed=2), 3)
    assert a == b and a != c
    assert a[0][0][0] == 1.0 + draws(1, 1)[0][1]


def test_the_outputs_are_the_channels_and_lost():
    assert [o.name for o in Link.OUTPUTS] == [*CHANNELS, "lost"]


def test_a_delay_of_one_step_and_of_a_million_is_taken_and_one_more_is_not():
    # the class as imported and as a fresh import makes it (the parameter checks are
    # built when the class body runs: a fresh import runs them again)
    from blocks import ParameterError
    from conftest import fresh_class
    for cls in (Link, fresh_class(Link)):
        for delay in (1.0, 1e6):
            cls(name="l", delay=delay).initialize(0.0)
        for delay in (0.0, 1e6 + 1):
            with pytest.raises(ParameterError) as e:
                cls(name="l", delay=delay).initialize(0.0)
            assert "must be a whole number from 1 to 1e+06" in str(e.value)
