"""Pins the declared interface of the other built-in blocks (``controllers/``: the
reference, the disturbance, the control laws, the tracker, the links and the
avoidance): what its FMU's modelDescription.xml shows a user (names, defaults,
units, descriptions, feed-through dependencies) and which values each parameter
check accepts (the letters of ``conftest.CHECKS``).

A slip in a declaration (a unit, a default, an output's ``depends``, a description
that says the wrong thing, a check that lets ``p_drop = 1`` through) changes no
trajectory the other tests look at, so this table is compared field by field. A change
to a block's interface is made here on purpose, in the same commit.
"""
import math

import pytest

from blocks import registry

from conftest import assert_declared, fresh_class

#: block -> its declared interface, in the form conftest.assert_declared compares
DECLARED = {
    'EightTrajectory': (
        'Eight-shaped reference trajectory with analytic heading, speed and turn rate',
        [
            ('amplitude', 2.0, 'm', 'half-width A of the eight along x', 'bb....'),
            ('period', 80.0, 's', 'time T of one lap', 'bb....'),
            ('x_center', 0.0, 'm', 'x of the crossing point', '......'),
            ('y_center', 0.0, 'm', 'y of the crossing point', '......'),
        ], [
        ], [
            ('x', 'm', 'reference x', ()),
            ('y', 'm', 'reference y', ()),
            ('theta', 'rad', 'reference heading atan2(ydot, xdot)', ()),
            ('v', 'm/s', 'reference speed', ()),
            ('omega', 'rad/s', 'reference turn rate', ()),
        ], {}),
    'StepDisturbance': (
        'Matched velocity disturbance rho(t): a schedule of Heaviside steps (eq. 45)',
        [
            ('rho0', 0.0, 'm/s', 'value before any step', '......'),
            ('t_1', 0.0, 's', 'time of step 1', '......'),
            ('a_1', 0.0, 'm/s', 'height of step 1 (0 = unused slot)', '......'),
            ('t_2', 0.0, 's', 'time of step 2', '......'),
            ('a_2', 0.0, 'm/s', 'height of step 2 (0 = unused slot)', '......'),
            ('t_3', 0.0, 's', 'time of step 3', '......'),
            ('a_3', 0.0, 'm/s', 'height of step 3 (0 = unused slot)', '......'),
            ('t_4', 0.0, 's', 'time of step 4', '......'),
            ('a_4', 0.0, 'm/s', 'height of step 4 (0 = unused slot)', '......'),
            ('t_5', 0.0, 's', 'time of step 5', '......'),
            ('a_5', 0.0, 'm/s', 'height of step 5 (0 = unused slot)', '......'),
            ('t_6', 0.0, 's', 'time of step 6', '......'),
            ('a_6', 0.0, 'm/s', 'height of step 6 (0 = unused slot)', '......'),
            ('t_7', 0.0, 's', 'time of step 7', '......'),
            ('a_7', 0.0, 'm/s', 'height of step 7 (0 = unused slot)', '......'),
            ('t_8', 0.0, 's', 'time of step 8', '......'),
            ('a_8', 0.0, 'm/s', 'height of step 8 (0 = unused slot)', '......'),
        ], [
        ], [
            ('rho', 'm/s', "matched disturbance (add to the robots' rho input)", ()),
        ], {}),
    'Sbsmc': (
        'Separation-bearing sliding-mode formation controller (SBSMC): u = -B_s^-1 A_s - G sign(sigma*) - K sigma*',
        [
            ('L_d', 1.0, 'm', "desired separation from the leader's axle point (0 for the leader)", 'a.....'),
            ('Psi_d', 2.356194490192345, 'rad', 'desired bearing (pi = straight behind)', '......'),
            ('d_l', 0.25, 'm', "leader's look-ahead distance (0 when tracking the reference)", 'a.....'),
            ('d', 0.25, 'm', 'own look-ahead distance', 'a.....'),
            ('Lambda1', 5.0, '1', 'sliding surface gain on e1', 'bb....'),
            ('Lambda2', 5.0, '1', 'sliding surface gain on e2', 'bb....'),
            ('Lambda3', 0.2, '1', 'sliding surface gain on e3', 'bb....'),
            ('k1', 0.01, '1/s', 'proportional reaching gain K11', 'a.....'),
            ('k2', 0.01, '1/s', 'proportional reaching gain K22', 'a.....'),
            ('b_min', 0.001, '1', 'singularity guard: |b| is kept >= b_min', 'bb....'),
            ('g1', 0.01, 'm/s', 'switching gain G11', 'a.....'),
            ('g2', 0.01, 'rad/s', 'switching gain G22', 'a.....'),
        ], [
            ('x_l', 0.0, 'm', "leader's x (look-ahead point)"),
            ('y_l', 0.0, 'm', "leader's y (look-ahead point)"),
            ('theta_l', 0.0, 'rad', "leader's heading"),
            ('v_l', 0.0, 'm/s', "leader's commanded linear velocity"),
            ('omega_l', 0.0, 'rad/s', "leader's commanded angular velocity"),
            ('x', 0.0, 'm', 'own x (look-ahead point)'),
            ('y', 0.0, 'm', 'own y (look-ahead point)'),
            ('theta', 0.0, 'rad', 'own heading'),
        ], [
            ('v', 'm/s', 'commanded linear velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('omega', 'rad/s', 'commanded angular velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('L', 'm', 'measured separation (eq. 10)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('Psi', 'rad', 'measured bearing (eq. 10), wrapped to [-pi, pi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_L', 'm', 'formation error L_d - L', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_Psi', 'rad', 'formation error wrap(Psi_d - Psi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e1', 'm', 'tracking error along own heading (eq. 6)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('e2', 'm', 'tracking error across own heading (eq. 6)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('e3', 'rad', 'heading error wrap(theta_l - theta)', ('theta_l', 'theta')),
            ('sigma1', 'm', 'sliding variable Lambda1 e1 (eq. 13)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma2', 'm', 'sliding variable Lambda2 e2 + Lambda3 e3 (eq. 13)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma_star1', 'm', 'diagonalized sliding variable (B_s^T sigma)_1 (eq. 23)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma_star2', 'm', 'diagonalized sliding variable (B_s^T sigma)_2 (eq. 23)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('guard_hits', '1', 'samples so far (this one included) at which |b| < b_min was lifted', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
        ], {}),
    'Afsbsmc': (
        'Adaptive fuzzy separation-bearing sliding-mode formation controller (AFSBSMC): u = -B_s^-1 A_s - F(sigma*) - K sigma*, chatter-free',
        [
            ('L_d', 1.0, 'm', "desired separation from the leader's axle point (0 for the leader)", 'a.....'),
            ('Psi_d', 2.356194490192345, 'rad', 'desired bearing (pi = straight behind)', '......'),
            ('d_l', 0.25, 'm', "leader's look-ahead distance (0 when tracking the reference)", 'a.....'),
            ('d', 0.25, 'm', 'own look-ahead distance', 'a.....'),
            ('Lambda1', 5.0, '1', 'sliding surface gain on e1', 'bb....'),
            ('Lambda2', 5.0, '1', 'sliding surface gain on e2', 'bb....'),
            ('Lambda3', 0.2, '1', 'sliding surface gain on e3', 'bb....'),
            ('k1', 0.01, '1/s', 'proportional reaching gain K11', 'a.....'),
            ('k2', 0.01, '1/s', 'proportional reaching gain K22', 'a.....'),
            ('b_min', 0.001, '1', 'singularity guard: |b| is kept >= b_min', 'bb....'),
            ('gamma', 1.0, '1', 'adaptation gain of eq. (33) (the print shows none: 1)', 'a.....'),
        ], [
            ('x_l', 0.0, 'm', "leader's x (look-ahead point)"),
            ('y_l', 0.0, 'm', "leader's y (look-ahead point)"),
            ('theta_l', 0.0, 'rad', "leader's heading"),
            ('v_l', 0.0, 'm/s', "leader's commanded linear velocity"),
            ('omega_l', 0.0, 'rad/s', "leader's commanded angular velocity"),
            ('x', 0.0, 'm', 'own x (look-ahead point)'),
            ('y', 0.0, 'm', 'own y (look-ahead point)'),
            ('theta', 0.0, 'rad', 'own heading'),
        ], [
            ('v', 'm/s', 'commanded linear velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('omega', 'rad/s', 'commanded angular velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('L', 'm', 'measured separation (eq. 10)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('Psi', 'rad', 'measured bearing (eq. 10), wrapped to [-pi, pi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_L', 'm', 'formation error L_d - L', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_Psi', 'rad', 'formation error wrap(Psi_d - Psi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e1', 'm', 'tracking error along own heading (eq. 6)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('e2', 'm', 'tracking error across own heading (eq. 6)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('e3', 'rad', 'heading error wrap(theta_l - theta)', ('theta_l', 'theta')),
            ('sigma1', 'm', 'sliding variable Lambda1 e1 (eq. 13)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma2', 'm', 'sliding variable Lambda2 e2 + Lambda3 e3 (eq. 13)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma_star1', 'm', 'diagonalized sliding variable (B_s^T sigma)_1 (eq. 23)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma_star2', 'm', 'diagonalized sliding variable (B_s^T sigma)_2 (eq. 23)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('guard_hits', '1', 'samples so far (this one included) at which |b| < b_min was lifted', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
        ], {}),
    'DesaiFl': (
        'Desai-Ostrowski-Kumar separation-bearing controller by input-output feedback linearization: first-order decay of e_L and e_Psi',
        [
            ('L_d', 1.0, 'm', "desired separation from the leader's axle point (0 for the leader)", 'a.....'),
            ('Psi_d', 2.356194490192345, 'rad', 'desired bearing (pi = straight behind)', '......'),
            ('d_l', 0.25, 'm', "leader's look-ahead distance (0 when tracking the reference)", 'a.....'),
            ('d', 0.25, 'm', 'own look-ahead distance (> 0: the linearization needs it)', 'bb....'),
            ('a_L', 1.0, '1/s', "decay rate of e_L (and of the leader's position error)", 'bb....'),
            ('a_Psi', 1.0, '1/s', 'decay rate of e_Psi', 'bb....'),
            ('L_min', 0.05, 'm', 'singularity guard: L is kept >= L_min', 'bb....'),
        ], [
            ('x_l', 0.0, 'm', "leader's x (look-ahead point)"),
            ('y_l', 0.0, 'm', "leader's y (look-ahead point)"),
            ('theta_l', 0.0, 'rad', "leader's heading"),
            ('v_l', 0.0, 'm/s', "leader's commanded linear velocity"),
            ('omega_l', 0.0, 'rad/s', "leader's commanded angular velocity"),
            ('x', 0.0, 'm', 'own x (look-ahead point)'),
            ('y', 0.0, 'm', 'own y (look-ahead point)'),
            ('theta', 0.0, 'rad', 'own heading'),
        ], [
            ('v', 'm/s', 'commanded linear velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('omega', 'rad/s', 'commanded angular velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('L', 'm', 'measured separation (eq. 10)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('Psi', 'rad', 'measured bearing (eq. 10), wrapped to [-pi, pi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_L', 'm', 'formation error L_d - L', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_Psi', 'rad', 'formation error wrap(Psi_d - Psi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('guard_hits', '1', 'samples so far (this one included) at which L < L_min was lifted', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
        ], {}),
    'SbsmcSat': (
        'SBSMC with a boundary layer: u = -B_s^-1 A_s - G sat(sigma*/phi) - K sigma*, continuous',
        [
            ('L_d', 1.0, 'm', "desired separation from the leader's axle point (0 for the leader)", 'a.....'),
            ('Psi_d', 2.356194490192345, 'rad', 'desired bearing (pi = straight behind)', '......'),
            ('d_l', 0.25, 'm', "leader's look-ahead distance (0 when tracking the reference)", 'a.....'),
            ('d', 0.25, 'm', 'own look-ahead distance', 'a.....'),
            ('Lambda1', 5.0, '1', 'sliding surface gain on e1', 'bb....'),
            ('Lambda2', 5.0, '1', 'sliding surface gain on e2', 'bb....'),
            ('Lambda3', 0.2, '1', 'sliding surface gain on e3', 'bb....'),
            ('k1', 0.01, '1/s', 'proportional reaching gain K11', 'a.....'),
            ('k2', 0.01, '1/s', 'proportional reaching gain K22', 'a.....'),
            ('b_min', 0.001, '1', 'singularity guard: |b| is kept >= b_min', 'bb....'),
            ('g1', 0.01, 'm/s', 'switching gain G11', 'a.....'),
            ('g2', 0.01, 'rad/s', 'switching gain G22', 'a.....'),
            ('phi1', 0.05, 'm', 'boundary-layer width on sigma*_1 (0 = sign)', 'a.....'),
            ('phi2', 0.05, 'm', 'boundary-layer width on sigma*_2 (0 = sign)', 'a.....'),
        ], [
            ('x_l', 0.0, 'm', "leader's x (look-ahead point)"),
            ('y_l', 0.0, 'm', "leader's y (look-ahead point)"),
            ('theta_l', 0.0, 'rad', "leader's heading"),
            ('v_l', 0.0, 'm/s', "leader's commanded linear velocity"),
            ('omega_l', 0.0, 'rad/s', "leader's commanded angular velocity"),
            ('x', 0.0, 'm', 'own x (look-ahead point)'),
            ('y', 0.0, 'm', 'own y (look-ahead point)'),
            ('theta', 0.0, 'rad', 'own heading'),
        ], [
            ('v', 'm/s', 'commanded linear velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('omega', 'rad/s', 'commanded angular velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('L', 'm', 'measured separation (eq. 10)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('Psi', 'rad', 'measured bearing (eq. 10), wrapped to [-pi, pi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_L', 'm', 'formation error L_d - L', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_Psi', 'rad', 'formation error wrap(Psi_d - Psi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e1', 'm', 'tracking error along own heading (eq. 6)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('e2', 'm', 'tracking error across own heading (eq. 6)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('e3', 'rad', 'heading error wrap(theta_l - theta)', ('theta_l', 'theta')),
            ('sigma1', 'm', 'sliding variable Lambda1 e1 (eq. 13)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma2', 'm', 'sliding variable Lambda2 e2 + Lambda3 e3 (eq. 13)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma_star1', 'm', 'diagonalized sliding variable (B_s^T sigma)_1 (eq. 23)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma_star2', 'm', 'diagonalized sliding variable (B_s^T sigma)_2 (eq. 23)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('guard_hits', '1', 'samples so far (this one included) at which |b| < b_min was lifted', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
        ], {}),
    'SuperTwisting': (
        "Super-twisting sliding-mode formation controller on sigma* (Levant; gains by Moreno and Osorio's condition), continuous",
        [
            ('L_d', 1.0, 'm', "desired separation from the leader's axle point (0 for the leader)", 'a.....'),
            ('Psi_d', 2.356194490192345, 'rad', 'desired bearing (pi = straight behind)', '......'),
            ('d_l', 0.25, 'm', "leader's look-ahead distance (0 when tracking the reference)", 'a.....'),
            ('d', 0.25, 'm', 'own look-ahead distance', 'a.....'),
            ('Lambda1', 5.0, '1', 'sliding surface gain on e1', 'bb....'),
            ('Lambda2', 5.0, '1', 'sliding surface gain on e2', 'bb....'),
            ('Lambda3', 0.2, '1', 'sliding surface gain on e3', 'bb....'),
            ('k1', 0.01, '1/s', 'proportional reaching gain K11', 'a.....'),
            ('k2', 0.01, '1/s', 'proportional reaching gain K22', 'a.....'),
            ('b_min', 0.001, '1', 'singularity guard: |b| is kept >= b_min', 'bb....'),
            ('C1', 0.02, 'm/s2', 'bound on the rate of the perturbation of sigma*_1', 'a.....'),
            ('C2', 0.02, 'm/s2', 'bound on the rate of the perturbation of sigma*_2', 'a.....'),
        ], [
            ('x_l', 0.0, 'm', "leader's x (look-ahead point)"),
            ('y_l', 0.0, 'm', "leader's y (look-ahead point)"),
            ('theta_l', 0.0, 'rad', "leader's heading"),
            ('v_l', 0.0, 'm/s', "leader's commanded linear velocity"),
            ('omega_l', 0.0, 'rad/s', "leader's commanded angular velocity"),
            ('x', 0.0, 'm', 'own x (look-ahead point)'),
            ('y', 0.0, 'm', 'own y (look-ahead point)'),
            ('theta', 0.0, 'rad', 'own heading'),
        ], [
            ('v', 'm/s', 'commanded linear velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('omega', 'rad/s', 'commanded angular velocity', ('x_l', 'y_l', 'theta_l', 'v_l', 'omega_l', 'x', 'y', 'theta')),
            ('L', 'm', 'measured separation (eq. 10)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('Psi', 'rad', 'measured bearing (eq. 10), wrapped to [-pi, pi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_L', 'm', 'formation error L_d - L', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e_Psi', 'rad', 'formation error wrap(Psi_d - Psi)', ('x_l', 'y_l', 'theta_l', 'x', 'y')),
            ('e1', 'm', 'tracking error along own heading (eq. 6)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('e2', 'm', 'tracking error across own heading (eq. 6)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('e3', 'rad', 'heading error wrap(theta_l - theta)', ('theta_l', 'theta')),
            ('sigma1', 'm', 'sliding variable Lambda1 e1 (eq. 13)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma2', 'm', 'sliding variable Lambda2 e2 + Lambda3 e3 (eq. 13)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma_star1', 'm', 'diagonalized sliding variable (B_s^T sigma)_1 (eq. 23)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('sigma_star2', 'm', 'diagonalized sliding variable (B_s^T sigma)_2 (eq. 23)', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
            ('guard_hits', '1', 'samples so far (this one included) at which |b| < b_min was lifted', ('x_l', 'y_l', 'theta_l', 'x', 'y', 'theta')),
        ], {}),
    'VelocityTracker': (
        'Velocity tracker (backstepping into the dynamics): a kinematic command (v, omega) into wheel torques and motor voltages',
        [
            ('k_v', 20.0, '1/s', 'rate of the linear velocity loop', 'bb....'),
            ('k_omega', 20.0, '1/s', 'rate of the angular velocity loop', 'bb....'),
            ('tau_max', 0.0, 'N.m', 'wheel torque limit, turning first (0 = none)', 'a.....'),
            ('u_max', 0.0, 'V', 'armature voltage limit, turning first (0 = none)', 'a.....'),
            ('m', 1.0, 'kg', 'model mass', 'bb....'),
            ('I', 0.00423, 'kg.m2', 'model yaw inertia', 'bb....'),
            ('r', 0.033, 'm', 'model wheel radius', 'bb....'),
            ('b', 0.08, 'm', 'model half axle length', 'bb....'),
            ('R', 8.5714, 'Ohm', 'model armature resistance', 'bb....'),
            ('k', 0.0041448, 'V.s/rad', 'model motor constant', 'bb....'),
            ('N', 258.5, '1', 'model gear ratio', 'bb....'),
            ('c_f', 0.10089, 'N.m.s/rad', 'model wheel friction', 'a.....'),
        ], [
            ('v_c', 0.0, 'm/s', "commanded linear velocity (a kinematic controller's v)"),
            ('omega_c', 0.0, 'rad/s', "commanded angular velocity (a kinematic controller's omega)"),
            ('v', 0.0, 'm/s', 'measured linear velocity'),
            ('omega', 0.0, 'rad/s', 'measured angular velocity'),
        ], [
            ('tau_R', 'N.m', 'right wheel torque', ('v_c', 'omega_c', 'v', 'omega')),
            ('tau_L', 'N.m', 'left wheel torque', ('v_c', 'omega_c', 'v', 'omega')),
            ('u_R', 'V', 'right armature voltage giving tau_R', ('v_c', 'omega_c', 'v', 'omega')),
            ('u_L', 'V', 'left armature voltage giving tau_L', ('v_c', 'omega_c', 'v', 'omega')),
        ], {}),
    'Link': (
        'Leader-to-follower link: delay of n >= 1 steps, Bernoulli packet dropout holding the last value, Gaussian noise on the pose (seeded)',
        [
            ('delay', 1.0, '1', 'transport delay in communication steps', 'ggg.g.'),
            ('p_drop', 0.0, '1', 'probability that a packet is lost', 'e..eee'),
            ('sigma_xy', 0.0, 'm', 'standard deviation of the noise on x and y', 'a.....'),
            ('sigma_theta', 0.0, 'rad', 'standard deviation of the noise on theta', 'a.....'),
            ('seed', 0.0, '1', "seed of the link's random numbers", 'f.f.f.'),
            ('x0', 0.0, 'm', 'x held until the first packet arrives', '......'),
            ('y0', 0.0, 'm', 'y held until the first packet arrives', '......'),
            ('theta0', 0.0, 'rad', 'theta held until the first packet arrives', '......'),
            ('v0', 0.0, 'm/s', 'v held until the first packet arrives', '......'),
            ('omega0', 0.0, 'rad/s', 'omega held until the first packet arrives', '......'),
        ], [
            ('x_s', 0.0, 'm', 'x sent by the leader'),
            ('y_s', 0.0, 'm', 'y sent by the leader'),
            ('theta_s', 0.0, 'rad', 'theta sent by the leader'),
            ('v_s', 0.0, 'm/s', 'v sent by the leader'),
            ('omega_s', 0.0, 'rad/s', 'omega sent by the leader'),
        ], [
            ('x', 'm', 'x received', ()),
            ('y', 'm', 'y received', ()),
            ('theta', 'rad', 'theta received', ()),
            ('v', 'm/s', 'v received', ()),
            ('omega', 'rad/s', 'omega received', ()),
            ('lost', '1', "packets lost so far (this step's included)", ()),
        ], {}),
    'InstantLink': (
        'Leader-to-follower link without delay: Bernoulli packet dropout holding the last value, Gaussian noise on the pose (seeded)',
        [
            ('p_drop', 0.0, '1', 'probability that a packet is lost', 'e..eee'),
            ('sigma_xy', 0.0, 'm', 'standard deviation of the noise on x and y', 'a.....'),
            ('sigma_theta', 0.0, 'rad', 'standard deviation of the noise on theta', 'a.....'),
            ('seed', 0.0, '1', "seed of the link's random numbers", 'f.f.f.'),
            ('x0', 0.0, 'm', 'x held until the first packet arrives', '......'),
            ('y0', 0.0, 'm', 'y held until the first packet arrives', '......'),
            ('theta0', 0.0, 'rad', 'theta held until the first packet arrives', '......'),
            ('v0', 0.0, 'm/s', 'v held until the first packet arrives', '......'),
            ('omega0', 0.0, 'rad/s', 'omega held until the first packet arrives', '......'),
        ], [
            ('x_s', 0.0, 'm', 'x sent by the leader'),
            ('y_s', 0.0, 'm', 'y sent by the leader'),
            ('theta_s', 0.0, 'rad', 'theta sent by the leader'),
            ('v_s', 0.0, 'm/s', 'v sent by the leader'),
            ('omega_s', 0.0, 'rad/s', 'omega sent by the leader'),
        ], [
            ('x', 'm', 'x received', ('x_s', 'y_s', 'theta_s', 'v_s', 'omega_s')),
            ('y', 'm', 'y received', ('x_s', 'y_s', 'theta_s', 'v_s', 'omega_s')),
            ('theta', 'rad', 'theta received', ('x_s', 'y_s', 'theta_s', 'v_s', 'omega_s')),
            ('v', 'm/s', 'v received', ('x_s', 'y_s', 'theta_s', 'v_s', 'omega_s')),
            ('omega', 'rad/s', 'omega received', ('x_s', 'y_s', 'theta_s', 'v_s', 'omega_s')),
            ('lost', '1', "packets lost so far (this step's included)", ()),
        ], {}),
    'ObstacleAvoidance': (
        "Static circular obstacle avoidance: a repulsive potential field (Khatib) correcting a controller's (v, omega)",
        [
            ('d', 0.25, 'm', 'look-ahead distance of the robot', 'bb....'),
            ('eta', 0.002, 'm4/s', 'gain of the repulsive potential', 'a.....'),
            ('rho_0', 0.4, 'm', 'influence distance: no push beyond this clearance', 'bb....'),
            ('margin', 0.0, 'm', 'robot radius added to every obstacle', 'a.....'),
            ('rep_max', 5.0, 'm/s', 'bound on the repulsive velocity (0 = none)', 'a.....'),
            ('ox_1', 0.0, 'm', 'x of obstacle 1', '......'),
            ('oy_1', 0.0, 'm', 'y of obstacle 1', '......'),
            ('or_1', 0.0, 'm', 'radius of obstacle 1 (0 = unused slot)', 'a.....'),
            ('ox_2', 0.0, 'm', 'x of obstacle 2', '......'),
            ('oy_2', 0.0, 'm', 'y of obstacle 2', '......'),
            ('or_2', 0.0, 'm', 'radius of obstacle 2 (0 = unused slot)', 'a.....'),
            ('ox_3', 0.0, 'm', 'x of obstacle 3', '......'),
            ('oy_3', 0.0, 'm', 'y of obstacle 3', '......'),
            ('or_3', 0.0, 'm', 'radius of obstacle 3 (0 = unused slot)', 'a.....'),
            ('ox_4', 0.0, 'm', 'x of obstacle 4', '......'),
            ('oy_4', 0.0, 'm', 'y of obstacle 4', '......'),
            ('or_4', 0.0, 'm', 'radius of obstacle 4 (0 = unused slot)', 'a.....'),
        ], [
            ('v_c', 0.0, 'm/s', "commanded linear velocity (the controller's v)"),
            ('omega_c', 0.0, 'rad/s', "commanded angular velocity (the controller's omega)"),
            ('x', 0.0, 'm', 'own x (look-ahead point)'),
            ('y', 0.0, 'm', 'own y (look-ahead point)'),
            ('theta', 0.0, 'rad', 'own heading'),
        ], [
            ('v', 'm/s', 'corrected linear velocity', ('v_c', 'omega_c', 'x', 'y', 'theta')),
            ('omega', 'rad/s', 'corrected angular velocity', ('v_c', 'omega_c', 'x', 'y', 'theta')),
            ('clearance', 'm', 'smallest clearance of the look-ahead or the axle point to an obstacle (1e9 m when there is none)', ('x', 'y', 'theta')),
            ('repulsion', 'm/s', 'magnitude of the repulsive velocities (look-ahead plus axle point)', ('x', 'y', 'theta')),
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


@pytest.mark.parametrize("value", [math.inf, math.nan])
@pytest.mark.parametrize("name,param", [("Link", "seed"), ("Link", "delay"),
                                        ("InstantLink", "seed")])
def test_a_whole_number_parameter_refuses_inf_and_nan_with_a_parameter_error(name, param, value):
    from blocks import ParameterError
    block = registry.get(name)(**{param: value})
    with pytest.raises(ParameterError, match=f"parameter {param} = {value!r} is refused"):
        block.initialize(0.0)
