# Measured propeller shaft speed (pulse counter / tachometer).
# 1 rpm = 2*pi/60 rad/s; the NPS AUV II propeller limit 1500 rpm = 157.08 rad/s.

std_msgs/Header header        # stamp: time of the measurement

float64 angular_velocity      # rad/s, positive = ahead thrust
