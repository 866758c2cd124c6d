"""Pins the declared interface of the plant's built-in blocks (``plant/``: the
kinematic and the dynamic robot) field by field, as test_declarations_controllers.py
does for the others (its docstring says why). A change to a block's interface is made
here on purpose, in the same commit."""
import pytest

from blocks import registry

from conftest import assert_declared, fresh_class

#: block -> its declared interface, in the form conftest.assert_declared compares
DECLARED = {
    'WmrPlant': (
        'Non-holonomic wheeled mobile robot, kinematics at the look-ahead point (eq. 1-3), exact zero-order-hold step',
        [
            ('d', 0.25, 'm', 'distance from the rear-axle midpoint to the look-ahead point', 'a.....'),
            ('x0', 0.0, 'm', 'initial x of the look-ahead point', '......'),
            ('y0', 0.0, 'm', 'initial y of the look-ahead point', '......'),
            ('theta0', 0.0, 'rad', 'initial heading', '......'),
            ('v_max', 0.0, 'm/s', 'linear velocity limit, 0 = none', 'a.....'),
            ('omega_max', 0.0, 'rad/s', 'angular velocity limit, 0 = none', 'a.....'),
        ], [
            ('v', 0.0, 'm/s', 'commanded linear velocity'),
            ('omega', 0.0, 'rad/s', 'commanded angular velocity'),
            ('rho', 0.0, 'm/s', 'matched disturbance added to the linear velocity (eq. 3)'),
            ('delta_x', 0.0, 'm/s', 'general disturbance on xdot (eq. 1)'),
            ('delta_y', 0.0, 'm/s', 'general disturbance on ydot (eq. 1)'),
            ('delta_theta', 0.0, 'rad/s', 'general disturbance on thetadot (eq. 1)'),
        ], [
            ('x', 'm', 'x of the look-ahead point', ()),
            ('y', 'm', 'y of the look-ahead point', ()),
            ('theta', 'rad', 'heading (not wrapped)', ()),
        ], {}),
    'WmrDynamicPlant': (
        'Differential-drive robot with body dynamics (Fierro-Lewis) and optional DC motors, torque or voltage inputs with saturation, exact ZOH step',
        [
            ('d', 0.25, 'm', 'distance from the rear-axle midpoint to the look-ahead point', 'a.....'),
            ('x0', 0.0, 'm', 'initial x of the look-ahead point', '......'),
            ('y0', 0.0, 'm', 'initial y of the look-ahead point', '......'),
            ('theta0', 0.0, 'rad', 'initial heading', '......'),
            ('v0', 0.0, 'm/s', 'initial linear velocity', '......'),
            ('omega0', 0.0, 'rad/s', 'initial angular velocity', '......'),
            ('m', 1.0, 'kg', 'mass', 'bb....'),
            ('I', 0.00423, 'kg.m2', 'yaw moment of inertia about the axle midpoint', 'bb....'),
            ('r', 0.033, 'm', 'wheel radius', 'bb....'),
            ('b', 0.08, 'm', 'half the axle length (wheel separation / 2)', 'bb....'),
            ('motor', 0.0, '1', '0: wheel torques tau_R, tau_L in; 1: DC motors, voltages u_R, u_L in', 'c.c.cc'),
            ('R', 8.5714, 'Ohm', 'armature resistance', 'bb....'),
            ('L', 0.001, 'H', 'armature inductance (0: neglected)', 'a.....'),
            ('k', 0.0041448, 'V.s/rad', 'motor constant (back-EMF = torque constant)', 'bb....'),
            ('N', 258.5, '1', 'gear ratio (motor turns per wheel turn)', 'bb....'),
            ('c_f', 0.10089, 'N.m.s/rad', "viscous friction of each wheel's gears and bearings", 'a.....'),
            ('tau_max', 0.0, 'N.m', 'wheel torque limit with motor = 0 (0 = none)', 'a.....'),
            ('u_max', 0.0, 'V', 'armature voltage limit with motor = 1 (0 = none)', 'a.....'),
        ], [
            ('tau_R', 0.0, 'N.m', 'right wheel torque (used when motor = 0)'),
            ('tau_L', 0.0, 'N.m', 'left wheel torque (used when motor = 0)'),
            ('u_R', 0.0, 'V', 'right armature voltage (used when motor = 1)'),
            ('u_L', 0.0, 'V', 'left armature voltage (used when motor = 1)'),
            ('rho', 0.0, 'm/s', 'matched disturbance added to the linear velocity (eq. 3)'),
            ('delta_x', 0.0, 'm/s', 'general disturbance on xdot (eq. 1)'),
            ('delta_y', 0.0, 'm/s', 'general disturbance on ydot (eq. 1)'),
            ('delta_theta', 0.0, 'rad/s', 'general disturbance on thetadot (eq. 1)'),
        ], [
            ('x', 'm', 'x of the look-ahead point', ()),
            ('y', 'm', 'y of the look-ahead point', ()),
            ('theta', 'rad', 'heading (not wrapped)', ()),
            ('v', 'm/s', 'linear velocity of the axle midpoint', ()),
            ('omega', 'rad/s', 'angular velocity', ()),
            ('torque_R', 'N.m', 'right drive torque before friction: N k i_R with motors, else the torque applied over the last step', ()),
            ('torque_L', 'N.m', 'left drive torque before friction: N k i_L with motors, else the torque applied over the last step', ()),
            ('current_R', 'A', 'right armature current (0 without motors)', ()),
            ('current_L', 'A', 'left armature current (0 without motors)', ()),
            ('voltage_R', 'V', 'right armature voltage applied over the last step (0 without motors)', ()),
            ('voltage_L', 'V', 'left armature voltage applied over the last step (0 without motors)', ()),
            ('energy', 'J', 'kinetic plus magnetic energy', ()),
            ('work', 'J', 'input work since the start (mechanical or electrical)', ()),
            ('loss', 'J', 'energy dissipated since the start (armature R i^2 and friction)', ()),
        ], {}),
}


@pytest.mark.parametrize("name", list(DECLARED))
def test_the_declared_interface_of_every_builtin_block(name):
    assert_declared(registry.get(name), DECLARED[name])


@pytest.mark.parametrize("name", list(DECLARED))
def test_a_fresh_import_declares_the_same_interface(name):
    cls = fresh_class(registry.get(name))
    assert cls is not registry.get(name)
    assert_declared(cls, DECLARED[name], fresh=True)


@pytest.mark.parametrize("name", list(DECLARED))
def test_every_default_passes_its_own_check(name):
    cls = registry.get(name)
    block = cls()
    block.check_parameters()
    assert all(p.check(p.default) is None for p in cls.PARAMETERS)
