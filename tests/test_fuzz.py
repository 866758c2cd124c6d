"""Property-based fuzzing of everything that reads user input: the TOML and SSP network
loaders and the CLI's --set, --swap and --limit. Random and mutated inputs must either
load or raise the project's own NetworkError with a message, never anything else.
Together the tests below run 800 examples."""
import io
import zipfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.cli import _apply_options, parse_limit, parse_set, parse_swap
from orchestrator.errors import NetworkError
from orchestrator.formation.builder import preset
from orchestrator.networks.network import Network, load_toml, save_toml
from orchestrator.networks.ssp import load_ssp

FAST = settings(max_examples=160, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

scalars = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(),
                    st.text(max_size=12), st.sampled_from([10**400, -10**400, 2**63]))
values = st.recursive(scalars, lambda c: st.one_of(
    st.lists(c, max_size=4), st.dictionaries(st.text(max_size=8), c, max_size=4)),
    max_leaves=12)


def expect_own_error(fn, *args):
    try:
        return fn(*args)
    except NetworkError as exc:
        assert str(exc), "an error without a message"
        return None


def _paths(d, prefix=()):
    yield prefix
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for k, v in enumerate(d):
            yield from _paths(v, prefix + (k,))


VALID = preset("kinematic").to_dict()
PATHS = [p for p in _paths(VALID) if p]


def _leaf(path):
    node = VALID
    for key in path:
        node = node[key]
    return not isinstance(node, (dict, list))


LEAVES = [p for p in PATHS if _leaf(p)]
# what a number field meets in practice: the edge values, and anything else
edgy = st.sampled_from([10**400, -10**400, 2**63, float("nan"), float("inf"), -1.0, 0.0,
                        True, "1.0", "", None, [], {}])


@FAST
@given(st.sampled_from(LEAVES) | st.sampled_from(PATHS), edgy | values, st.booleans())
def test_mutated_network_tables_load_or_raise_network_error(path, junk, delete):
    import copy
    data = copy.deepcopy(VALID)
    node = data
    for key in path[:-1]:
        node = node[key]
    if delete and isinstance(node, dict):
        del node[path[-1]]
    else:
        node[path[-1]] = junk
    expect_own_error(Network.from_dict, data)


@FAST
@given(values)
def test_random_tables_load_or_raise_network_error(data):
    expect_own_error(Network.from_dict, data)


def mutate(data, text: bytes, most: int, longest_cut: int, inserts) -> bytearray:
    """Up to ``most`` random edits of ``text``: a byte flipped, a run cut, a snippet
    inserted."""
    raw = bytearray(text)
    for _ in range(data.draw(st.integers(1, most))):
        pos = data.draw(st.integers(0, max(len(raw) - 1, 0)))
        op = data.draw(st.sampled_from(["flip", "cut", "insert"]))
        if op == "flip" and raw:
            raw[pos] = data.draw(st.integers(0, 255))
        elif op == "cut":
            del raw[pos:pos + data.draw(st.integers(1, longest_cut))]
        else:
            raw[pos:pos] = data.draw(st.sampled_from(inserts))
    return raw


TOML_TEXT = None


@FAST
@given(st.data())
def test_mutated_toml_files_load_or_raise_network_error(tmp_path_factory, data):
    global TOML_TEXT
    if TOML_TEXT is None:
        p = tmp_path_factory.mktemp("toml") / "w.toml"
        save_toml(preset("kinematic"), p)
        TOML_TEXT = p.read_bytes()
    raw = mutate(data, TOML_TEXT, 6, 40,
                 [b'"', b"[", b"]]", b"=", b"\n[blocks.x]\n", b"1e999", b"\x00", b"\xff",
                  b'fmu = "Nope"', b"{", b"nan", b"-", b"\n[[connections]]\n"])
    path = tmp_path_factory.mktemp("m") / "m.toml"
    path.write_bytes(bytes(raw))
    expect_own_error(load_toml, path)


SSD = None


def small_ssp(ssd: bytes) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        for name in ("Afsbsmc", "EightTrajectory", "StepDisturbance", "WmrPlant"):
            z.writestr(f"resources/{name}.fmu", b"")
    return buf.getvalue()


@FAST
@given(st.data())
def test_mutated_ssp_files_load_or_raise_network_error(tmp_path_factory, fmu_paths, data):
    global SSD
    if SSD is None:
        from orchestrator.networks.ssp import export_ssp
        p = export_ssp(preset("kinematic"), tmp_path_factory.mktemp("ssp") / "w.ssp")
        with zipfile.ZipFile(p) as z:
            SSD = z.read("SystemStructure.ssd")
    raw = mutate(data, SSD, 4, 200,
                 [b"<", b">", b'"', b"<!DOCTYPE x [<!ENTITY e 'x'>]>", b"&e;", b"/>",
                  b'<ssd:Component name="x" source="../x.fmu"/>', b'source="/etc"',
                  b'<ssv:Real value="inf"/>', b"\x00", b'kind="input"', b'name=""'])
    path = tmp_path_factory.mktemp("s") / "m.ssp"
    path.write_bytes(small_ssp(bytes(raw)) if data.draw(st.booleans()) else bytes(raw))
    expect_own_error(load_ssp, path)


texts = st.text(alphabet=st.sampled_from(list("ij_ctrl.=kxv0123456789e+-. \tNnaI")),
                max_size=24) | st.text(max_size=24)


@settings(max_examples=160, deadline=None)
@given(texts, st.sampled_from(["set", "swap", "limit"]))
def test_cli_options_parse_or_raise_network_error(text, kind):
    parse = {"set": parse_set, "swap": parse_swap, "limit": parse_limit}[kind]
    got = expect_own_error(parse, text)
    if got is not None and kind == "set":
        inst, param, value = got
        assert inst and param and isinstance(value, (float, int, str))   # typed: docs/networks.md
    if got is not None and kind == "limit":
        assert got[1] > 0
    # and applied to a network: unknown instances and parameters are refused too
    net = preset("kinematic")

    class Args:
        stop = step = None
        set = [text] if kind == "set" else []
        swap = [text] if kind == "swap" else []
    expect_own_error(_apply_options, net, Args)
