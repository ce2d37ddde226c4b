# A setpoint for one control loop; the topic names the loop and its unit:
#   setpoint/speed   - surge speed through the water, m/s
#   setpoint/heading - compass heading, rad clockwise from north (marine convention)
#   setpoint/depth   - depth of the vehicle origin, m, positive DOWN
# Published latched (transient local) so that a controller that (re)starts gets
# the current value at once. A value outside the loop's range is refused (speed
# +-3 m/s, heading +-4 pi rad, depth 0 to the depth controller's max_depth, the
# supervisor's envelope: 100 m by default), also with enabled = false.

std_msgs/Header header        # stamp: in force for the samples stamped at or after it (the
                              # newest such); with the controllers' lockstep: true, for the
                              # samples of this stamp (within their sync_slop)

float64 value
bool enabled                  # false: the loop is released: for each sample it sends
                              # NEUTRAL_OUTPUT, 0 (rudder and stern plane centred,
                              # propeller stopped), not the last command; it resets its
                              # controller once, when released (enabled again, it starts
                              # from a fresh one), and publishes ControllerState
                              # active = false with this value as the setpoint. A stale
                              # input still gives the safe output, safety stage 3 its
                              # fixed output.
