# Sensor errors and ocean current of the plant (parameter `environment_file`; the
# package default). Every error term is on or off by configuration: a term written here
# replaces the built-in default term (utm_auv_sim/sensor_errors.py, DEFAULTS, with the
# source of every number); a term not written keeps its default. `enabled: false` at the
# top of sensor_errors makes every sensor ideal. One `seed` parameter of the plant drives
# every random process; each sensor and term has its own stream.
#
# Defaults in force (see the README's sensor table):
#   compass      0.5 deg RMS noise, 0.002 deg/sqrt(s) bias random walk, 0.1 deg resolution
#   gyro         0.01 deg/s/sqrt(Hz) noise density, 3e-5 deg/s/sqrt(s) bias random walk
#   inclinometer 0.1 deg noise, 0.01 deg resolution
#   pressure     500 Pa noise (0.01 % of a 50 bar full scale), 100 Pa resolution
#   dvl          1 mm/s + 0.3 % of speed noise, 1 mm/s resolution, 0.5 % burst dropout (3 samples)
#   propeller    256 pulses per revolution
# Given but off: constant biases, scale factors, DVL latency 0.1 s.
#
# Units in the keys: every physical value is a one-entry mapping {unit: number} (or
# {unit: [numbers]}); a bare number is refused with the accepted forms. Per sensor:
# compass and inclinometer deg | rad, gyro deg_s | rad_s, pressure pa | kpa | bar,
# dvl m_s | mm_s, propeller rad_s | rpm; a noise density takes <unit>_per_sqrt_hz, a
# bias random walk <unit>_per_sqrt_s, a latency delay s | ms. Dimensionless values stay
# bare: proportional, fraction, ppm, probability, burst_length, pulses_per_revolution.
# For example (each replaces the default term):
#   compass:
#     noise: {enabled: true, std: {deg: 0.5}}
#     bias_random_walk: {enabled: true, std: {deg_per_sqrt_s: 0.002}}
#   gyro:
#     noise: {enabled: true, density: {deg_s_per_sqrt_hz: 0.01}}
#     bias: {enabled: true, value: {deg_s: [0.02, 0.02, 0.02]}}
#   pressure:
#     quantisation: {enabled: true, step: {pa: 100}}
#   dvl:
#     noise: {enabled: true, std: {mm_s: 1}, proportional: 0.003}
#     latency: {enabled: true, delay: {s: 0.1}}
sensor_errors:
  enabled: true

# The current is on exactly when `enabled: true` (a speed with `enabled: false` is an
# error, never silently ignored). Units in the keys as above: speed {m_s: ..}, direction
# the water flows TOWARDS, clockwise from north, {deg: ..} or {rad: ..}, vertical
# {m_s: ..}; optional depth profile and Gauss-Markov part (utm_auv_sim/ocean_current.py),
# e.g.
#   enabled: true
#   speed: {m_s: 0.3}
#   direction: {deg: 90}             # towards east
#   gauss_markov:
#     enabled: true
#     direction: {std: {deg: 10}, tau: {s: 600}}
ocean_current:
  enabled: false
