# A setpoint for one control loop; the topic names the loop and its unit:
#   setpoint/speed   - surge speed through the water, m/s
#   setpoint/heading - compass heading, rad clockwise from north (marine convention)
#   setpoint/depth   - depth of the vehicle origin, m, positive DOWN
# Published latched (transient local) so that a controller that (re)starts gets
# the current value at once.

std_msgs/Header header

float64 value
bool enabled                  # false: the loop is released (controller outputs its neutral value)
