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
sensor_errors:
  enabled: true

# The current is on exactly when `enabled: true` (a speed with `enabled: false` is an
# error, never silently ignored). speed m/s, direction rad the water flows TOWARDS
# (clockwise from north), vertical m/s; optional depth profile and Gauss-Markov part
# (utm_auv_sim/ocean_current.py).
ocean_current:
  enabled: false
