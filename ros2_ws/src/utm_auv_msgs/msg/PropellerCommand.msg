# Commanded propeller shaft speed.
# The stamp is the time of the sensor sample(s) the command was computed from,
# not the wall clock at which it was sent.

std_msgs/Header header

float64 angular_velocity      # rad/s, positive = ahead thrust (1500 rpm = 157.08 rad/s)
