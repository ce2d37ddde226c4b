# Internal state of one control loop, for monitoring and tuning: published with every
# command the loop computes (active = true) and with every command it sends instead of
# computing one (released loop, safe output, safety stage 3: active = false); not for a
# sample on which the loop only repeats its last command. Units are those of the loop
# (see the fields' owner):
#   speed:   setpoint/measurement in m/s,   output in rad/s (propeller)
#   heading: setpoint/measurement in rad,   output in rad (rudder)
#   depth:   setpoint/measurement in m,     output in rad (stern plane)

std_msgs/Header header        # stamp: time of the inputs the output was computed from (the
                              # safe output of a stale input: the node clock time)

string controller             # "speed", "heading" or "depth"
float64 setpoint              # NaN while the loop flies its safe output
float64 measurement           # NaN when active = false
float64 error                 # setpoint - measurement (heading: wrapped to (-pi, pi]);
                              # NaN when active = false
float64 output                # command sent, after saturation
float64 output_unsaturated    # command before saturation
bool saturated                # true when |output_unsaturated| >= the output limit (the
                              # output is at its limit)
float64 integral              # integrator state: the loop error integrated over time, in
                              # error units x s (speed: m/s*s = m, heading: rad*s, depth:
                              # m*s); 0 when active = false
float64 inner_setpoint        # depth loop: commanded pitch (rad); NaN for the other loops
                              # and when active = false
float64 sliding_surface       # sigma of the sliding-mode law (rad s; heading and depth loops
                              # with law sliding_mode); NaN for the PID laws and when
                              # active = false
bool active                   # false when the loop is released (output 0), its inputs are
                              # missing/stale (the safe output) or in safety stage 3 (its
                              # fixed output)
