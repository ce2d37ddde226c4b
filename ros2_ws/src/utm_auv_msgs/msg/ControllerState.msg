# Internal state of one control loop, published on every control update, for
# monitoring and tuning. Units are those of the loop (see the fields' owner):
#   speed:   setpoint/measurement in m/s,   output in rad/s (propeller)
#   heading: setpoint/measurement in rad,   output in rad (rudder)
#   depth:   setpoint/measurement in m,     output in rad (stern plane)

std_msgs/Header header        # stamp: time of the inputs the output was computed from

string controller             # "speed", "heading" or "depth"
float64 setpoint
float64 measurement
float64 error                 # setpoint - measurement (heading: wrapped to (-pi, pi])
float64 output                # command sent, after saturation
float64 output_unsaturated    # command before saturation
bool saturated                # true when output != output_unsaturated
float64 integral              # integrator state (unit of output)
float64 inner_setpoint        # depth loop: commanded pitch (rad); NaN for the other loops
bool active                   # false when the loop is released (output 0), its inputs are
                              # missing/stale (the safe output) or in safety stage 3 (its
                              # fixed output)
