"""The one unit interface: every backend's unit is a ``Unit``, made by the factory for
its backend, and each names the master's neutral calls as its own in its messages."""
import pytest

from orchestrator.fmi.cache import FmuCache
from orchestrator.fmi.factory import make_unit
from orchestrator.fmi.fmi2 import Fmi2Unit
from orchestrator.fmi.fmi3 import Fmi3Unit
from orchestrator.fmi.fmu import FmuUnit
from orchestrator.fmi.inprocess import InProcessUnit
from orchestrator.fmi.isolate import IsolatedUnit
from orchestrator.fmi.unit import Call, FmiCallError, Unit

UNIT_CLASSES = (Fmi2Unit, Fmi3Unit, InProcessUnit, IsolatedUnit)


@pytest.mark.parametrize("cls", UNIT_CLASSES, ids=lambda c: c.__name__)
def test_every_unit_class_implements_the_whole_interface(cls):
    assert issubclass(cls, Unit)
    assert not cls.__abstractmethods__, f"{cls.__name__} lacks {cls.__abstractmethods__}"


def test_the_shared_fmu_base_and_the_interface_are_not_units_themselves():
    with pytest.raises(TypeError, match="abstract"):
        Unit()
    with pytest.raises(TypeError, match="abstract"):
        FmuUnit("a", "b.fmu", None)


@pytest.fixture(scope="module")
def wmr3(tmp_path_factory):
    from fmus.build import build_fmus
    return build_fmus(tmp_path_factory.mktemp("wmr3"), names=["WmrPlant"], fmi=3)["WmrPlant"]


#: backend -> (make_unit's options, the ref, its step's name, its Real get's name)
BACKENDS = {
    "fmi2": ({}, "WmrPlant", "fmi2DoStep", "fmi2GetReal"),
    "fmi3": ({}, None, "fmi3DoStep", "fmi3GetFloat64"),
    "isolated": ({"isolate": True}, "WmrPlant", "fmi2DoStep", "fmi2GetReal"),
    "inprocess": ({"backend": "inprocess"}, "WmrPlant", "step", "outputs"),
}
CLASS_OF = {"fmi2": Fmi2Unit, "fmi3": Fmi3Unit, "isolated": IsolatedUnit,
            "inprocess": InProcessUnit}


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_each_backend_says_the_neutral_calls_as_its_own(backend, fmu_paths, wmr3):
    options, ref, step_name, get_name = BACKENDS[backend]
    cache = FmuCache()
    try:
        unit = make_unit("w", str(wmr3) if ref is None else ref, cache=cache, **options)
        try:
            assert isinstance(unit, Unit) and type(unit) is CLASS_OF[backend]
            # the documented call order, up to a step
            unit.instantiate(0.0, 1.0)
            unit.set_parameters({"x0": 0.75})
            unit.enter_initialization()
            get, buf = unit.reader("Real", ["x", "y"])
            assert get() == 0 and list(buf) == [0.75, 0.0]
            unit.exit_initialization()
            assert unit.stepper()(0.0, 0.1, 1) == 0
            assert unit.call_name(Call.DO_STEP) == step_name
            assert unit.call_name(Call.get("Real")) == get_name
            for call, name in ((Call.DO_STEP, step_name), (Call.get("Real"), get_name)):
                with pytest.raises(FmiCallError) as e:
                    unit.fail(call, 3, 0.5)
                message = str(e.value)
                assert message.startswith("instance 'w'") and "\n" not in message
                assert f": {name} returned error at t = 0.5 s" in message, message
                assert "fmi2" not in message or backend in ("fmi2", "isolated"), message
        finally:
            unit.close()
    finally:
        cache.close()
