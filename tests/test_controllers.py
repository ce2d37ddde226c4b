"""The speed, heading and depth controllers: unit tests with numbers, then closed-loop
tuning tests of the DEFAULT parameters against the NPS AUV II model (no ROS).

Conventions (see the controller modules): NED / FRD, z = depth positive down, theta
positive nose up, psi clockwise from north; positive rudder turns to port, positive
stern plane pitches the nose down; shaft speed in rad/s.
"""
import math
import os
import random
import subprocess
import sys
from dataclasses import dataclass

import pytest

from utm_auv_control import depth_controller, heading_controller, speed_controller
from utm_auv_control.depth_controller import DepthController
from utm_auv_control.heading_controller import HeadingController, wrap_angle
from utm_auv_common.parameters import Param
from utm_auv_control.parameters import RPM_TO_RAD_S, validate
from utm_auv_control.speed_controller import SpeedController
from utm_auv_sim import vehicle_model as vm

DEG = math.pi / 180.0
SPEED = speed_controller.PARAMETERS
HEADING = heading_controller.PARAMETERS
DEPTH = depth_controller.PARAMETERS
ALL_SPECS = (SPEED, HEADING, DEPTH)
MAX_SHAFT = 1500.0 * RPM_TO_RAD_S
MAX_FIN = 20.0 * DEG


def default(specs, name):
    return specs[name].default


# Unit tests pin their gains (the tuned defaults, spelled out) so that the numbers below
# do not move when the defaults are retuned; the closed-loop tests use the defaults.
def speed(**overrides):
    return SpeedController(**{'kp': 500.0, 'ki': 20.0, **overrides})


# The laws alone: measurement filters and deadband off (filters.py has their own tests).
BARE_HEADING = {'heading_filter_time': 0.0, 'rate_filter_time': 0.0, 'output_deadband': 0.0}
BARE_DEPTH = {'depth_filter_time': 0.0, 'pitch_filter_time': 0.0, 'rate_filter_time': 0.0,
              'output_deadband': 0.0}


def heading(**overrides):
    return HeadingController(**{'kp': 1.5, 'ki': 0.02, 'kd': 10.0,
                                'integral_band': 3.0 * DEG, **BARE_HEADING, **overrides})


def depth(**overrides):
    return DepthController(**{'kp': 0.12, 'ki': 0.002, 'k_theta': 2.0, 'k_q': 2.0,
                              'max_pitch': 15.0 * DEG, **BARE_DEPTH, **overrides})


# --------------------------------------------------------------- parameter specs
@pytest.mark.parametrize('specs', ALL_SPECS, ids=('speed', 'heading', 'depth'))
def test_parameter_specs_are_complete_and_consistent(specs):
    assert {'kp', 'ki', 'control_period', 'max_dt'} <= set(specs)
    for name, spec in specs.items():
        assert spec.name == name
        assert spec.description
        assert validate(specs, name, spec.default) is None
        assert type(spec.default).__name__ == {'float_array': 'list'}.get(spec.type, spec.type)
        if spec.type not in ('bool', 'str'):        # a str is a choice (law)
            assert spec.unit
            assert spec.minimum < spec.maximum


def test_defaults_are_the_specified_limits_and_rates():
    assert default(SPEED, 'max_rpm') * RPM_TO_RAD_S == pytest.approx(157.0796, abs=1e-4)
    assert default(SPEED, 'feedforward') is True
    assert default(SPEED, 'feedforward_coefficient') == 0.012
    assert default(HEADING, 'max_rudder') == pytest.approx(20.0 * DEG)
    assert default(DEPTH, 'max_stern_plane') == pytest.approx(20.0 * DEG)
    assert 15.0 * DEG <= default(DEPTH, 'max_pitch') <= 20.0 * DEG
    assert default(SPEED, 'control_period') == 0.2
    assert default(HEADING, 'control_period') == default(DEPTH, 'control_period') == 0.1
    for cls, specs in ((SpeedController, SPEED), (HeadingController, HEADING),
                       (DepthController, DEPTH)):
        assert cls().parameters == {name: spec.default for name, spec in specs.items()}


def test_validate_rejects_wrong_types():
    reason = validate(HEADING, 'kp', 'fast')
    assert 'kp' in reason and 'number' in reason and "'fast'" in reason
    assert 'kp' in validate(HEADING, 'kp', True)           # a bool is not a number
    assert validate(HEADING, 'kp', 2) is None              # an int is a float
    assert 'feedforward' in validate(SPEED, 'feedforward', 1)
    assert 'true or false' in validate(SPEED, 'feedforward', 'yes')
    assert validate(SPEED, 'feedforward', False) is None
    counts = {'count': Param('count', 3, 'an integer', minimum=0, maximum=10)}
    assert 'integer' in validate(counts, 'count', 2.0)
    assert 'integer' in validate(counts, 'count', True)
    assert validate(counts, 'count', 7) is None


@pytest.mark.parametrize('value', (math.nan, math.inf, -math.inf))
def test_validate_rejects_non_finite_numbers(value):
    reason = validate(DEPTH, 'k_theta', value)
    assert 'k_theta' in reason and 'finite' in reason


def test_validate_rejects_out_of_range_naming_parameter_value_and_range():
    spec = HEADING['max_rudder']
    reason = validate(HEADING, 'max_rudder', 2.0)
    assert 'max_rudder' in reason and '2.0' in reason
    assert spec.range_text in reason and 'rad' in reason
    assert 'out of range' in validate(SPEED, 'kp', -1.0)
    assert validate(HEADING, 'max_rudder', spec.maximum) is None   # bounds are inclusive
    assert 'unknown' in validate(HEADING, 'k_p', 1.0)


def test_param_checks_its_own_default():
    with pytest.raises(ValueError, match='gain'):
        Param('gain', 5.0, 'a gain', minimum=0.0, maximum=1.0)
    with pytest.raises(TypeError):
        Param('name', 'x', 'a name', type='text')
    assert type(Param('gain', 1, 'a gain', minimum=0, maximum=2, type='float').default) \
        is float


def test_constructor_overrides_are_validated():
    assert heading(kp=2.0).parameters['kp'] == 2.0
    with pytest.raises(ValueError, match='kp'):
        heading(kp='x')
    with pytest.raises(ValueError, match='unknown'):
        heading(gain=1.0)
    with pytest.raises(ValueError, match='max_pitch'):
        depth(max_pitch=math.nan)


def test_refused_set_parameter_raises_the_validate_reason_and_keeps_the_value():
    c = speed()
    with pytest.raises(ValueError) as exc:
        c.set_parameter('max_rpm', 1e5)
    assert str(exc.value) == validate(SPEED, 'max_rpm', 1e5)
    assert c.parameters['max_rpm'] == 1500.0


def test_valid_set_parameter_changes_the_next_output():
    e = 2.0 * DEG
    c = heading()
    assert c.update(0.0, e, 0.0, 0.0).output == pytest.approx(-1.5 * e)
    c.set_parameter('kp', 3.0)
    out = c.update(0.1, e, 0.0, 0.0)
    assert out.output == pytest.approx(-(3.0 * e + 0.02 * e * 0.1))

    s = speed()
    assert s.update(0.0, 1.5, 1.5).output == pytest.approx(125.0)
    s.set_parameter('feedforward', False)
    assert s.update(0.2, 1.5, 1.5).output == 0.0

    d = depth()
    assert d.update(0.0, 30.0, 10.0, 0.0, 0.0).inner_setpoint == pytest.approx(-15.0 * DEG)
    d.set_parameter('max_pitch', 10.0 * DEG)
    assert d.update(0.1, 30.0, 10.0, 0.0, 0.0).inner_setpoint == pytest.approx(-10.0 * DEG)


# ------------------------------------------------------------ control laws, signs
def test_speed_law_feedforward_plus_pi():
    c = speed()
    out = c.update(0.0, 1.2, 1.2)
    assert out.output == pytest.approx(1.2 / 0.012) and out.error == 0.0
    out = c.update(0.2, 1.2, 1.1)                       # too slow: more shaft speed
    assert out.output == pytest.approx(100.0 + 500.0 * 0.1 + 20.0 * 0.1 * 0.2)
    assert out.integral == pytest.approx(0.02)
    assert math.isnan(out.inner_setpoint)


def test_heading_law_signs_and_numbers():
    c = heading()
    e, r = 2.0 * DEG, 0.01
    out = c.update(0.0, e, 0.0, r)
    assert out.output == pytest.approx(-(1.5 * e - 10.0 * r))
    assert c.update(0.1, e, 0.0, 0.0).output < 0.0      # turn to starboard: rudder < 0
    c.reset()
    assert c.update(0.0, 0.0, 0.0, 0.02).output > 0.0   # turning starboard: damp to port
    assert math.isnan(out.inner_setpoint)


def test_depth_cascade_signs_and_numbers():
    c = depth()
    out = c.update(0.0, 11.0, 10.0, 0.0, 0.0)           # 1 m too shallow
    assert out.inner_setpoint == pytest.approx(-0.12)   # nose down
    assert out.output == pytest.approx(2.0 * 0.12)      # positive plane: nose down
    c.reset()
    out = c.update(0.0, 10.0, 10.0, 0.05, 0.01)         # on depth, nose up and rising
    assert out.inner_setpoint == 0.0
    assert out.output == pytest.approx(2.0 * 0.05 + 2.0 * 0.01)
    c.reset()
    assert c.update(0.0, 9.0, 10.0, 0.0, 0.0).inner_setpoint == pytest.approx(0.12)


# ------------------------------------------------------------------ wrap-around
def test_wrap_angle_range_is_minus_pi_exclusive_to_pi_inclusive():
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3.0 * math.pi) == math.pi
    assert wrap_angle(2.0 * math.pi + 0.1) == pytest.approx(0.1)
    assert wrap_angle(-190.0 * DEG) == pytest.approx(170.0 * DEG)


@pytest.mark.parametrize('setpoint, measured, error', [
    (350.0, 10.0, -20.0),     # across north to port
    (10.0, 350.0, 20.0),      # across north to starboard
    (10.0, -10.0, 20.0),      # measured heading in (-180, 180]
    (370.0, 0.0, 10.0),
    (190.0, 0.0, -170.0),
    (180.0, 0.0, 180.0),      # exactly opposite: the (-180, 180] convention
])
def test_heading_error_takes_the_short_way(setpoint, measured, error):
    out = heading().update(0.0, setpoint * DEG, measured * DEG, 0.0)
    assert out.error == pytest.approx(error * DEG)
    assert math.copysign(1.0, out.output) == -math.copysign(1.0, error)


def test_a_turn_through_south_keeps_its_direction_through_compass_noise():
    """180 deg commanded: compass noise flips the sign of the wrapped error, the latch
    holds the first direction (taking the error the long way round) until the turn is
    well under way; with the latch off the rudder bangs between its limits."""
    noise = [0.3, -0.3, 0.2, -0.4, 0.1, -0.2, -0.5, 0.4]            # deg
    h = heading()
    outs = [h.update(0.1 * k, math.pi, n * DEG, 0.0) for k, n in enumerate(noise)]
    assert all(o.error == pytest.approx(math.pi - n * DEG) for o, n in zip(outs, noise))
    assert all(o.output == -MAX_FIN for o in outs)                 # to starboard, always
    # Still latched at 161 deg to go (the compass reads -161: wrapped, +161 the long way)
    # and released at 159 deg to go (pi - 2 * 10 deg = 160 deg).
    assert h.update(1.0, math.pi, 19.0 * DEG, 0.0).error == pytest.approx(161.0 * DEG)
    assert h.update(1.1, math.pi, 21.0 * DEG, 0.0).error == pytest.approx(159.0 * DEG)
    # Released: the next turn through south may take the other direction.
    assert h.update(1.2, math.pi, -0.2 * DEG, 0.0).error == pytest.approx(-179.8 * DEG)
    # A reset forgets the latch; without the latch the rudder follows the noise.
    h.reset()
    assert h.update(2.0, math.pi, 0.3 * DEG, 0.0).error > 0
    off = heading(turn_latch_band=0.0)
    rudders = [off.update(0.1 * k, math.pi, n * DEG, 0.0).output for k, n in enumerate(noise)]
    assert rudders == [-MAX_FIN if n > 0 else MAX_FIN for n in noise]


# ------------------------------------------------------------------- saturation
def test_saturation_clips_and_flags():
    h = heading().update(0.0, 90.0 * DEG, 0.0, 0.0)
    assert h.output == -MAX_FIN and h.saturated
    assert h.output_unsaturated == pytest.approx(-1.5 * math.pi / 2.0)

    s = speed().update(0.0, 3.0, 1.0)
    assert s.output == pytest.approx(MAX_SHAFT) and s.saturated
    assert s.output_unsaturated == pytest.approx(250.0 + 500.0 * 2.0)
    s = speed().update(0.0, 0.0, 1.5)
    assert s.output == pytest.approx(-MAX_SHAFT) and s.saturated

    d = depth().update(0.0, 30.0, 10.0, 10.0 * DEG, 0.0)
    assert d.inner_setpoint == pytest.approx(-15.0 * DEG)
    assert d.output == MAX_FIN and d.saturated
    assert d.output_unsaturated == pytest.approx(2.0 * 25.0 * DEG)

    small = heading().update(0.0, 1.0 * DEG, 0.0, 0.0)
    assert not small.saturated and small.output == small.output_unsaturated


def test_changed_limit_applies_at_once():
    c = heading()
    c.update(0.0, 90.0 * DEG, 0.0, 0.0)
    c.set_parameter('max_rudder', 10.0 * DEG)
    assert c.update(0.1, 90.0 * DEG, 0.0, 0.0).output == pytest.approx(-10.0 * DEG)


# ------------------------------------------------------------------ anti-windup
def test_speed_integrator_stays_bounded_and_unwinds_at_once():
    # Held back 0.02 m/s below a 1.5 m/s setpoint for 1000 s (5 Hz): a plain
    # integrator would reach 20 m and keep the command saturated for ~950 s after the
    # error changes sign. Clamping stops it where the command reaches the limit.
    c = speed()
    kp, ki, dt = 500.0, 20.0, 0.2
    for k in range(5001):
        out = c.update(k * dt, 1.5, 1.48)
    assert out.output == pytest.approx(MAX_SHAFT, rel=1e-12)
    assert out.integral == pytest.approx((MAX_SHAFT - 125.0 - kp * 0.02) / ki)   # 1.104 m
    out = c.update(5001 * dt, 1.5, 1.52)                  # now 0.02 m/s too fast
    assert not out.saturated
    assert out.output == pytest.approx(MAX_SHAFT - 2.0 * kp * 0.02 - ki * 0.02 * dt)


def test_heading_integrator_does_not_wind_up_while_proportional_saturates():
    c = heading(integral_band=math.pi)          # the band alone would hold it
    for k in range(10001):                                # 1000 s at 10 Hz, 57 deg off
        out = c.update(k * 0.1, 1.0, 0.0, 0.0)
    assert out.saturated and out.integral == 0.0          # plain: 1000 rad s
    out = c.update(1000.1, 0.0, 0.05, 0.0)                # now 2.9 deg past the setpoint
    assert not out.saturated
    assert out.output == pytest.approx(1.5 * 0.05 + 0.02 * 0.05 * 0.1)


def test_heading_integrator_unwinds_while_saturated():
    c = heading()
    c.update(0.0, 2.0 * DEG, 0.0, 0.0)
    for k in range(1, 201):
        out = c.update(k * 0.1, 2.0 * DEG, 0.0, 0.0)
    wound = out.integral
    assert wound == pytest.approx(20.0 * 2.0 * DEG)
    # A yaw rate saturates the output the other way; integrating a negative error
    # reduces the integral, so it is allowed although the output is saturated.
    out = c.update(20.1, -2.0 * DEG, 0.0, -0.1)
    assert out.saturated and out.integral == pytest.approx(wound - 0.2 * DEG)


def test_depth_integrator_bounded_during_long_dive_and_pitch_command_leaves_limit():
    c = depth()
    for k in range(5001):                                 # 500 s held 20 m too shallow
        out = c.update(k * 0.1, 30.0, 10.0, -13.0 * DEG, 0.0)
    assert out.inner_setpoint == pytest.approx(-15.0 * DEG) and out.integral == 0.0
    out = c.update(500.1, 30.0, 30.5, 0.0, 0.0)           # 0.5 m too deep: outside the band
    assert out.inner_setpoint == pytest.approx(0.12 * 0.5) and out.integral == 0.0
    out = c.update(500.2, 30.0, 30.2, 0.0, 0.0)           # 0.2 m: inside, integrating
    assert out.inner_setpoint == pytest.approx(0.12 * 0.2 + 0.002 * 0.2 * 0.1)


def test_depth_integrates_only_within_the_integral_band():
    c = depth()                                # band 0.3 m (the default)
    assert c.parameters['integral_band'] == 0.3
    c.update(0.0, 12.0, 10.0, 0.0, 0.0)
    assert c.update(0.1, 12.0, 10.0, 0.0, 0.0).integral == 0.0       # 2 m: not yet
    assert c.update(0.2, 10.25, 10.0, 0.0, 0.0).integral == pytest.approx(0.025)
    c.set_parameter('integral_band', 1000.0)                         # always, as before
    assert c.update(0.3, 12.0, 10.0, 0.0, 0.0).integral == pytest.approx(0.225)


def test_zero_ki_holds_the_integral_so_raising_ki_is_bumpless():
    c = heading(ki=0.0)
    for k in range(100):
        out = c.update(k * 0.1, 2.0 * DEG, 0.0, 0.0)
    assert out.integral == 0.0
    c.set_parameter('ki', 0.01)
    assert c.update(10.0, 2.0 * DEG, 0.0, 0.0).output == pytest.approx(
        -(1.5 + 0.01 * 0.1) * 2.0 * DEG)


def test_heading_integrates_only_within_the_integral_band():
    c = heading()                               # band 3 deg
    c.update(0.0, 10.0 * DEG, 0.0, 0.0)
    assert c.update(0.1, 10.0 * DEG, 0.0, 0.0).integral == 0.0
    assert c.update(0.2, 2.0 * DEG, 0.0, 0.0).integral == pytest.approx(0.2 * DEG)
    c.set_parameter('integral_band', math.pi)
    assert c.update(0.3, 10.0 * DEG, 0.0, 0.0).integral == pytest.approx(1.2 * DEG)


# ------------------------------------------------------------ time and inputs
def test_integration_step_comes_from_the_stamps():
    c = depth()
    e = 0.1
    assert c.update(10.0, e, 0.0, 0.0, 0.0).integral == 0.0                # first call
    assert c.update(10.1, e, 0.0, 0.0, 0.0).integral == pytest.approx(0.01)
    assert c.update(10.1, e, 0.0, 0.0, 0.0).integral == pytest.approx(0.01)  # dt = 0
    assert c.update(10.0, e, 0.0, 0.0, 0.0).integral == pytest.approx(0.01)  # backwards
    assert c.update(12.0, e, 0.0, 0.0, 0.0).integral == pytest.approx(0.01)  # gap > max_dt
    assert c.update(12.5, e, 0.0, 0.0, 0.0).integral == pytest.approx(0.06)
    c.set_parameter('max_dt', 5.0)
    assert c.update(14.5, e, 0.0, 0.0, 0.0).integral == pytest.approx(0.26)
    c.reset()
    assert c.update(20.0, e, 0.0, 0.0, 0.0).integral == 0.0


@pytest.mark.parametrize('make, names', [
    (SpeedController, ('t', 'setpoint_speed', 'measured_speed')),
    (HeadingController, ('t', 'setpoint_heading', 'measured_heading', 'yaw_rate')),
    (DepthController, ('t', 'setpoint_depth', 'measured_depth', 'pitch', 'pitch_rate')),
], ids=('speed', 'heading', 'depth'))
def test_non_finite_inputs_are_rejected_naming_the_input(make, names):
    for i, name in enumerate(names):
        for bad in (math.nan, math.inf, 'x'):
            c = make()
            c.update(*([0.0] * len(names)))
            args = [0.1] * len(names)
            args[i] = bad
            with pytest.raises(ValueError, match=f'input {name} '):
                c.update(*args)
            # the refused call left no trace: the next step integrates from t = 0
            expected = make()
            expected.update(*([0.0] * len(names)))
            assert repr(c.update(*([0.1] * len(names)))) == repr(
                expected.update(*([0.1] * len(names))))


def irregular_inputs(seed, count, width):
    """A reproducible input sequence with repeated, backwards and stale stamps."""
    rng = random.Random(seed)
    t, rows = 0.0, []
    for _ in range(count):
        t += rng.choice((0.1, 0.1, 0.1, 0.2, 0.0, -0.05, 3.0))
        rows.append((t, *(rng.uniform(-3.0, 3.0) for _ in range(width))))
    return rows


@pytest.mark.parametrize('make, width', [
    (SpeedController, 2), (HeadingController, 3), (DepthController, 4)],
    ids=('speed', 'heading', 'depth'))
def test_outputs_are_a_pure_function_of_the_input_sequence(make, width):
    rows = irregular_inputs(7, 500, width)
    first, second = make(), make()
    a = [repr(first.update(*row)) for row in rows]
    b = [repr(second.update(*row)) for row in rows]
    first.reset()
    c = [repr(first.update(*row)) for row in rows]
    assert a == b == c
    assert len(set(a)) > 400     # the sequence does exercise the controller


def test_controller_modules_do_not_import_rclpy():
    code = ('import sys; import utm_auv_control.speed_controller, '
            'utm_auv_control.heading_controller, utm_auv_control.depth_controller; '
            'sys.exit("rclpy" in sys.modules)')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    assert subprocess.run([sys.executable, '-c', code], env=env).returncode == 0


# ------------------------------------------------ closed loop against the model
H = 0.01                   # s, RK4 step of the model
SPEED_EVERY = 20           # model steps per speed update (5 Hz)
ATTITUDE_EVERY = 10        # model steps per heading and depth update (10 Hz)


@dataclass(frozen=True)
class Sample:
    """The vehicle and the commands at one 10 Hz update (SI units, psi unwrapped)."""

    t: float
    u: float
    psi: float
    z: float
    theta: float
    rudder: float
    stern_plane: float
    rudder_state: float
    stern_plane_state: float
    shaft_speed: float
    pitch_command: float


def fly(model, x, setpoints, t_end):
    """Fly the three default controllers at their rates with ideal measurements
    (compass heading in [0, 2 pi)); commands are held between updates. setpoints(t)
    -> (speed m/s, heading rad, depth m). Returns a Sample per 10 Hz update."""
    speed_loop, heading_loop = SpeedController(), HeadingController()
    depth_loop = DepthController()
    cmd = [0.0, 0.0, 0.0, 0.0, x[vm.N]]
    samples = []
    for k in range(round(t_end / H) + 1):
        t = k * H
        u_sp, psi_sp, z_sp = setpoints(t)
        if k % SPEED_EVERY == 0:
            cmd[4] = speed_loop.update(t, u_sp, x[vm.U]).output
        if k % ATTITUDE_EVERY == 0:
            compass = x[vm.PSI] % (2.0 * math.pi)
            cmd[0] = heading_loop.update(t, psi_sp, compass, x[vm.R]).output
            d = depth_loop.update(t, z_sp, x[vm.Z], x[vm.THETA], x[vm.Q])
            cmd[1] = d.output
            samples.append(Sample(t, x[vm.U], x[vm.PSI], x[vm.Z], x[vm.THETA], cmd[0],
                                  cmd[1], x[vm.DR], x[vm.DS], cmd[4], d.inner_setpoint))
        x = model.rk4_step(x, cmd, H)
    return samples


def between(samples, t0, t1):
    return [s for s in samples if t0 <= s.t <= t1]


def last_time_outside(samples, value, target, band):
    """The last sample time at which |value(s) - target| > band (None if never)."""
    outside = [s.t for s in samples if abs(value(s) - target) > band]
    return outside[-1] if outside else None


@pytest.fixture(scope='module')
def model():
    return vm.NpsAuv2Model(vm.load_vehicle())


@pytest.fixture(scope='module')
def mission(model):
    """The design study's mission: from 10 m, heading 0, 1 m/s (83.33 rad/s): speed
    1.5 m/s from t = 0, heading +10 deg from 50 s, depth 30 m from 150 s, to 400 s."""
    x = model.initial_state(u=1.0, depth=10.0, heading=0.0)
    x[vm.N] = vm.shaft_speed_for(model.params, 1.0)

    def setpoints(t):
        return 1.5, (10.0 * DEG if t >= 50.0 else 0.0), (30.0 if t >= 150.0 else 10.0)
    return fly(model, x, setpoints, 400.0)


def test_mission_speed_settles_within_2_percent(mission):
    for t0, t1 in ((40.0, 50.0), (350.0, 400.0)):
        worst = max(abs(s.u - 1.5) for s in between(mission, t0, t1))
        assert worst < 0.02 * 1.5, (t0, t1, worst)


def test_mission_heading_step(mission):
    after = between(mission, 50.0, 400.0)
    overshoot = max(s.psi for s in after) - 10.0 * DEG
    assert overshoot < 0.15 * 10.0 * DEG
    assert all(abs(s.psi - 10.0 * DEG) <= 0.5 * DEG for s in between(mission, 100.0, 150.0))
    assert all(abs(s.psi) <= 0.01 * DEG for s in between(mission, 0.0, 50.0))


def test_mission_depth_step(mission):
    assert max(s.z for s in mission) - 30.0 < 1.0
    settled = last_time_outside(between(mission, 150.0, 400.0), lambda s: s.z, 30.0, 0.25)
    assert settled < 300.0                   # settled within +-0.25 m well before 400 s
    assert all(abs(s.z - 10.0) < 0.25 for s in between(mission, 0.0, 150.0))


def test_mission_fins_and_pitch_stay_within_limits(mission):
    for s in mission:
        assert abs(s.rudder) <= MAX_FIN and abs(s.rudder_state) <= MAX_FIN + 1e-9
        assert abs(s.stern_plane) <= MAX_FIN and abs(s.stern_plane_state) <= MAX_FIN + 1e-9
        assert abs(s.shaft_speed) <= MAX_SHAFT
    assert max(abs(s.theta) for s in mission) <= default(DEPTH, 'max_pitch') + 2.0 * DEG


@pytest.fixture(scope='module')
def turn_across_north(model):
    """From 350 deg at 1.5 m/s and 10 m, a 10 deg heading setpoint (a 20 deg turn to
    starboard through north), for 100 s."""
    x = model.initial_state(u=1.5, depth=10.0, heading=350.0 * DEG)
    x[vm.N] = vm.shaft_speed_for(model.params, 1.5)
    return fly(model, x, lambda t: (1.5, 10.0 * DEG, 10.0), 100.0)


def test_heading_control_across_north_turns_the_short_way(turn_across_north):
    samples = turn_across_north
    assert samples[0].rudder == -MAX_FIN                   # hard to starboard
    assert min(s.psi for s in samples) >= 350.0 * DEG - 1e-6   # never to port
    assert all(abs(wrap_angle(s.psi)) < 12.0 * DEG for s in samples)   # nowhere near 180
    overshoot = max(s.psi for s in samples) - 370.0 * DEG
    assert overshoot < 0.15 * 20.0 * DEG
    assert all(abs(s.psi - 370.0 * DEG) <= 0.5 * DEG for s in between(samples, 60.0, 100.0))
