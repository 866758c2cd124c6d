"""Built FMUs: fmpy's validation, loading through FMU2Slave, and equality with the
plain Python blocks they wrap; the FMI 2.0 and 3.0 slaves over one adapter; each
FMU's default experiment, the block's own."""
import math
import os
import random
import zipfile
from ctypes import byref

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu
from fmpy import calloc, free

import controllers
from blocks import Block, BlockError, Output, registry
from conftest import run_cli
from controllers import paper
from controllers.avoidance import obstacle_parameters
from test_registry import GAIN

BLOCKS = {n: registry.get(n) for n in registry.builtin_names()}
PARAMS = {
    "WmrPlant": dict(x0=-1.2, y0=0.6, theta0=0.1, d=0.25),
    "EightTrajectory": dict(amplitude=2.0, period=80.0, x_center=0.1),
    "StepDisturbance": controllers.schedule_parameters(controllers.DISTURBANCE_PRESETS["three-pulses"]),
    "Sbsmc": dict(L_d=1.0, Psi_d=0.75 * math.pi),
    "Afsbsmc": dict(L_d=1.0, Psi_d=1.25 * math.pi, gamma=2.0),
    "DesaiFl": dict(L_d=1.0, Psi_d=0.75 * math.pi, a_L=0.5),
    "SbsmcSat": dict(L_d=1.0, Psi_d=0.75 * math.pi, phi1=0.1),
    "SuperTwisting": dict(L_d=1.0, Psi_d=1.25 * math.pi, C1=0.05),
    "WmrDynamicPlant": dict(x0=0.5, motor=1.0, u_max=1.5),
    "VelocityTracker": dict(k_v=30.0),
    "Link": dict(delay=3.0, p_drop=0.3, sigma_xy=0.01, sigma_theta=0.02, seed=5.0),
    "InstantLink": dict(p_drop=0.3, sigma_xy=0.01, seed=9.0),
    "ObstacleAvoidance": obstacle_parameters([(0.5, 0.5, 0.3), (-1.0, 0.0, 0.5)]),
}


class Loaded:
    """One FMU instance through fmpy, with its log captured."""

    def __init__(self, path, name="inst"):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.messages = []
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda c, n, s, cat, msg: self.messages.append(msg.decode()))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self.cb = cb
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=cb, loggingOn=True)


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_fmu_passes_fmpy_validation(fmu_paths, name):
    assert validate_fmu(str(fmu_paths[name])) == []


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_model_structure_declares_true_dependencies(fmu_paths, name):
    md = read_model_description(str(fmu_paths[name]))
    block = BLOCKS[name]
    deps = {u.variable.name: sorted(v.name for v in u.dependencies) for u in md.outputs}
    assert deps == {o.name: sorted(o.depends) for o in block.OUTPUTS}
    assert {u.variable.name for u in md.initialUnknowns} == {o.name for o in block.OUTPUTS}
    assert md.description and md.author and md.version
    for v in md.modelVariables:
        assert v.description.endswith("]") and v.unit


def test_fmu_bundles_no_numpy_and_no_build_tool(fmu_paths):
    with zipfile.ZipFile(fmu_paths["Afsbsmc"]) as z:
        sources = [n for n in z.namelist() if n.endswith(".py")]
        assert "resources/fmus/build.py" not in sources
        for n in sources:
            if n.startswith("resources/pythonfmu/"):
                continue
            text = z.read(n).decode()
            assert "import numpy" not in text and "import fmpy" not in text, n


def random_inputs(block, rng):
    return [rng.uniform(-2, 2) for _ in block.INPUTS]


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_fmu_gives_the_numbers_of_the_plain_block(fmu_paths, name):
    rng = random.Random(7)
    cls = BLOCKS[name]
    ref = cls(name="inst", **PARAMS[name])
    ref.initialize(0.0)
    inst = Loaded(fmu_paths[name])
    fmu, vr = inst.fmu, inst.vr
    fmu.setupExperiment(startTime=0.0)
    for k, v in PARAMS[name].items():
        fmu.setReal([vr[k]], [v])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    in_vr = [vr[i.name] for i in cls.INPUTS]
    out_vr = [vr[o.name] for o in cls.OUTPUTS]
    h = 0.005
    for k in range(400):
        u = random_inputs(cls, rng)
        if in_vr:
            fmu.setReal(in_vr, u)
            ref.set_inputs(u)
        # feed-through: outputs reflect the inputs with no doStep in between
        got, want = fmu.getReal(out_vr), ref.outputs()
        assert got == pytest.approx(list(want), abs=1e-12, rel=1e-12)
        fmu.doStep(k * h, h)
        ref.step(k * h, h)
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("name,param,value", [
    ("Sbsmc", "g1", -0.5), ("Afsbsmc", "b_min", 0.0), ("EightTrajectory", "period", 0.0),
    ("WmrPlant", "d", -1.0), ("StepDisturbance", "t_2", 1.0)])
def test_bad_parameter_is_refused_at_initialization(fmu_paths, name, param, value):
    inst = Loaded(fmu_paths[name], name="bad")
    fmu, vr = inst.fmu, inst.vr
    fmu.setupExperiment(startTime=0.0)
    if name == "StepDisturbance":     # step 2 before step 1: malformed
        fmu.setReal([vr["t_1"], vr["a_1"], vr["a_2"]], [5.0, 0.1, 0.1])
    fmu.setReal([vr[param]], [value])
    with pytest.raises(Exception, match="fmi2EnterInitializationMode failed"):
        fmu.enterInitializationMode()
    text = "\n".join(inst.messages)
    assert f"{param} = {value!r}" in text and "bad:" in text
    # pythonfmu reports fmi2Fatal: by FMI 2.0 no further call on this instance.


def test_parameters_can_be_set_in_initialization_mode(fmu_paths):
    # FMI 2.0 allows it for fixed/exact parameters, and libcosim does it.
    inst = Loaded(fmu_paths["WmrPlant"], name="late")
    fmu, vr = inst.fmu, inst.vr
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    assert fmu.getReal([vr["x"]]) == [0.0]
    fmu.setReal([vr["x0"], vr["theta0"]], [1.5, 0.25])
    assert fmu.getReal([vr["x"], vr["theta"]]) == [1.5, 0.25]   # initial unknowns follow
    fmu.exitInitializationMode()
    assert fmu.getReal([vr["x"], vr["theta"]]) == [1.5, 0.25]
    with pytest.raises(Exception):
        fmu.setReal([vr["x0"]], [2.0])
    assert any("x0 is fixed; set it before fmi2ExitInitializationMode" in m
               for m in inst.messages)


def test_a_bad_parameter_set_in_initialization_mode_fails_the_exit(fmu_paths):
    inst = Loaded(fmu_paths["WmrPlant"], name="late_bad")
    fmu, vr = inst.fmu, inst.vr
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["d"]], [-1.0])
    with pytest.raises(Exception, match="fmi2ExitInitializationMode failed"):
        fmu.exitInitializationMode()
    assert any("d = -1.0" in m for m in inst.messages)


def test_several_instances_of_one_fmu_in_one_process(fmu_paths):
    # pythonfmu 0.7.0 crashed at the second instance without keep_module_alive.
    instances = [Loaded(fmu_paths["WmrPlant"], name=f"p{k}") for k in range(6)]
    for k, inst in enumerate(instances):
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.setReal([inst.vr["x0"]], [float(k)])
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
    assert [i.fmu.getReal([i.vr["x"]])[0] for i in instances] == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    for inst in instances:
        inst.fmu.terminate()
        inst.fmu.fmi2FreeInstance(inst.fmu.component)


# -- one adapter under both FMI versions ------------------------------------------------


def _slaves(cls, name="inst"):
    """The FMI 2.0 and the FMI 3.0 slave of the block class ``cls``, in this process."""
    from fmus.base import BlockSlave
    from fmus.base3 import BlockSlave3
    return (type(f"{cls.__name__}2", (BlockSlave,), {"block_class": cls})(instance_name=name),
            type(f"{cls.__name__}3", (BlockSlave3,), {"block_class": cls})(instance_name=name))


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_the_fmi2_and_fmi3_slaves_of_a_block_give_the_same_values_through_one_adapter(name):
    from fmus.adapter import BlockAdapter
    cls = BLOCKS[name]
    two, three = _slaves(cls)
    assert type(two.adapter) is type(three.adapter) is BlockAdapter
    vr = {d.name: k for k, _, d in two.adapter.variables()}
    assert vr == {d.name: k for k, _, d in three.adapter.variables()}
    in_vr = [vr[i.name] for i in cls.INPUTS]
    out_vr = [vr[o.name] for o in cls.OUTPUTS]
    par_vr = [vr[p] for p in PARAMS[name]]
    two.setup_experiment(0.0)
    three.setup_experiment(0.0)
    two.set_real(par_vr, list(PARAMS[name].values()))
    three.set_float64(par_vr, list(PARAMS[name].values()))
    for slave in (two, three):
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
    rng = random.Random(11)
    h = 0.005
    for k in range(200):
        u = random_inputs(cls, rng)
        two.set_real(in_vr, u)
        three.set_float64(in_vr, u)
        assert two.get_real(out_vr) == three.get_float64(out_vr)
        assert two.get_real(in_vr + par_vr) == three.get_float64(in_vr + par_vr)
        assert two.do_step(k * h, h) and three.do_step(k * h, h)
    # the same refusal, each naming its own version's call
    messages = []
    for slave, put in ((two, two.set_real), (three, three.set_float64)):
        with pytest.raises(BlockError) as err:
            put([par_vr[0]], [1.0])
        messages.append(str(err.value))
    assert messages[0].replace("fmi2", "fmi3") == messages[1]
    assert messages[0] == (f"inst: parameter {list(PARAMS[name])[0]} is fixed; set it before "
                           "fmi2ExitInitializationMode")


class Breaks(Block):
    """Fails its step from t = 0.01 s on."""

    OUTPUTS = (Output("y", "1", "zero"),)

    def _reset(self, start_time):
        pass

    def _evaluate(self):
        return (0.0,)

    def _advance(self, t, h):
        if t >= 0.01:
            raise RuntimeError("broken")


def test_a_failing_step_is_the_same_discard_with_its_reason_in_both_versions():
    two, three = _slaves(Breaks, name="b")
    for slave in (two, three):
        slave.setup_experiment(0.0)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        assert slave.do_step(0.0, 0.01) is True
        assert slave.do_step(0.01, 0.01) is False     # discard, not an exception
    assert [(m.status.name, m.msg) for m in two.log_queue] == \
        [(m.status.name, m.msg) for m in three.log_queue] == \
        [("error", "b: step from t = 0.01 s failed: RuntimeError('broken')")]


# -- the default experiment is the block's own -----------------------------------------


def declared_experiment(md):
    """The FMU's ``DefaultExperiment`` as a block declares one: None, or the numbers
    it gives by ``start``, ``stop``, ``step``, ``tolerance``."""
    de = md.defaultExperiment
    if de is None:
        return None
    given = {"start": de.startTime, "stop": de.stopTime, "step": de.stepSize,
             "tolerance": de.tolerance}
    return {k: float(v) for k, v in given.items() if v is not None}


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_a_builtin_blocks_fmu_declares_the_default_experiment_of_its_block(fmu_paths, name):
    md = read_model_description(str(fmu_paths[name]))
    assert declared_experiment(md) == BLOCKS[name].DEFAULT_EXPERIMENT


def test_the_papers_blocks_declare_the_papers_experiment_and_the_plants_none(fmu_paths):
    papers = {"start": paper.START, "stop": paper.STOP, "step": paper.STEP}
    for name in ("EightTrajectory", "StepDisturbance", "Sbsmc", "Afsbsmc", "DesaiFl",
                 "SbsmcSat", "SuperTwisting"):
        assert declared_experiment(read_model_description(str(fmu_paths[name]))) == papers
    for name in ("WmrPlant", "WmrDynamicPlant"):
        assert read_model_description(str(fmu_paths[name])).defaultExperiment is None


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_user_blocks_fmu_declares_no_papers_experiment(tmp_path, capsys, fmi):
    src = tmp_path / "mine.py"
    code, _, err = run_cli(capsys, "new", "controller", "MyCtrl", "--out", src)
    assert code == 0, err
    code, out, err = run_cli(capsys, "build", "--fmi", fmi, f"{src}:MyCtrl",
                             "--out", tmp_path / "out")
    assert code == 0, err
    md = read_model_description(out.strip())
    assert md.fmiVersion.startswith(fmi) and md.defaultExperiment is None


def gain(experiment: str) -> str:
    """The source of a user block ``Gain`` (tests/test_registry.py's) that declares
    ``DEFAULT_EXPERIMENT = experiment``."""
    return GAIN.replace("class Gain(Block):\n",
                        f"class Gain(Block):\n    DEFAULT_EXPERIMENT = {experiment}\n")


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_user_blocks_fmu_declares_only_what_its_block_says(tmp_path, fmi):
    from fmus.build import build_block
    src = tmp_path / "gain.py"
    src.write_text(gain('{"stop": 30.0, "step": 0.01}'))
    fmu = build_block(f"{src}:Gain", tmp_path / "out", fmi=fmi)
    md = read_model_description(str(fmu))
    assert declared_experiment(md) == {"stop": 30.0, "step": 0.01}
    assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize("experiment,message", [
    ('{"end": 30.0}', "Gain.DEFAULT_EXPERIMENT: unknown key 'end'; the keys are start, "
                      "stop, step, tolerance"),
    ('{"stop": "later"}', "Gain.DEFAULT_EXPERIMENT: stop = 'later' must be a finite number"),
    ('(0.0, 30.0)', "Gain.DEFAULT_EXPERIMENT must be None or a dict of start, stop, step, "
                    "tolerance [s], got tuple"),
])
def test_a_malformed_default_experiment_is_refused_at_build_in_one_line(tmp_path, capsys,
                                                                         experiment, message):
    src = tmp_path / "gain.py"
    src.write_text(gain(experiment))
    code, _, err = run_cli(capsys, "build", f"{src}:Gain", "--out", tmp_path / "out")
    assert code == 2
    assert err.strip().splitlines() == [f"formation-cosim: error: {message}"]


# -- the FMU is written whole ----------------------------------------------------------


def test_a_link_planted_at_a_predictable_temporary_name_is_not_followed(tmp_path):
    # The builder wrote through ".NAME.PID.partial.fmu" beside the target: a link
    # planted there was followed and the file it points to overwritten.
    from fmus.build import build_block
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (out / f".WmrPlant.{os.getpid()}.partial.fmu").symlink_to(victim)
    fmu = build_block("WmrPlant", out, fmi=2)
    assert victim.read_text() == "keep me"
    assert zipfile.is_zipfile(fmu) and not fmu.is_symlink()
    assert not [p.name for p in out.iterdir() if p.name.endswith(".partial")]
