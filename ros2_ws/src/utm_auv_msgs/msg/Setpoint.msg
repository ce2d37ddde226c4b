# A setpoint for one control loop; the topic names the loop and its unit:
#   setpoint/speed   - surge speed through the water, m/s
#   setpoint/heading - compass heading, rad clockwise from north (marine convention)
#   setpoint/depth   - depth of the vehicle origin, m, positive DOWN
# Published latched (transient local) so that a controller that (re)starts gets
# the current value at once. A value outside the loop's range is refused (speed
# +-3 m/s, heading +-4 pi rad, depth 0 to the depth controller's max_depth, the
# supervisor's envelope: 100 m by default).

std_msgs/Header header

float64 value
bool enabled                  # false: the loop is released: it sends its neutral command, 0
                              # (rudder and stern plane centred, propeller stopped), resets its
                              # controller and reports active = false; a stale input still
                              # gives the safe output, safety stage 3 its fixed output
