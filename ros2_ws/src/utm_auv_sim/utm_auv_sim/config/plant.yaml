# Default parameters of the plant node (utm_auv_sim/plant_node.py declares the same
# values; tests/test_config_files.py keeps the two in step). Use with
#   ros2 run utm_auv_sim plant --ros-args --params-file <this file>
#   python3 scripts/plant.py --ros-args --params-file <this file>
/**/plant:
  ros__parameters:
    vehicle_file: ""                            # vehicle YAML; empty = the package default (NPS AUV II)
    mss_head_signs: false                       # reproduce the two sign regressions of the newest MSS file
    integration_rate_hz: 100.0                  # model integration rate (RK4 step = 1/rate), Hz
    time_mode: "realtime"                       # 'realtime' (wall clock), 'sim' (publish /clock, run real_time_factor x wall clock) or 'lockstep'
    lockstep_commands: ["propeller=10.0", "rudder=10.0", "stern_plane=10.0"]  # lockstep: commands due, 'channel=rate_hz' (the controllers' trigger rates)
    lockstep_timeout: 5.0                       # lockstep: wall seconds to wait for a due command before reporting an error and going on with the last command
    recorder_ack_topic: ""                      # lockstep: the bag recorder's acknowledgement topic (rosgraph_msgs/Clock); the plant passes instant t only once the recorder has acknowledged t - recorder_max_lag; '' = the recorder is not in the barrier
    recorder_max_lag: 1.0                       # lockstep: s of sim time the recorder may be behind the plant
    real_time_factor: 10.0                      # sim time per wall time in time_mode 'sim'
    wait_for_subscribers: ["all=0"]             # do not start the clock until each topic has this many subscribers: 'sensors/compass=2', 'all=1' = every topic
    duration: 0.0                               # stop after this much simulated time, s (0 = run until stopped)
    compass_rate_hz: 10.0                       # compass output rate, Hz (must divide the integration rate)
    gyro_rate_hz: 10.0                          # rate gyro output rate, Hz
    inclinometer_rate_hz: 10.0                  # inclinometer output rate, Hz
    pressure_rate_hz: 10.0                      # pressure sensor output rate, Hz
    dvl_rate_hz: 10.0                           # DVL output rate, Hz
    propeller_rate_hz: 10.0                     # propeller speed counter output rate, Hz
    ground_truth_rate_hz: 10.0                  # ground-truth odometry and fin angle rate, Hz
    environment_file: ""                        # sensor errors and ocean current YAML; '' = the package default (config/environment.yaml), 'ideal' = config/ideal.yaml
    seed: 0                                     # seed of every random process (sensor errors, random current)
    command_timeout: 2.0                        # plant time, s, without commands on a controlled channel before its safe value is applied (0 = never)
    safe_commands: ["rudder=0.0", "stern_plane=0.0", "propeller=0.0"]  # 'channel=value' applied when commands stop (rad; propeller rad/s)
    faults_file: ""                             # YAML with a 'faults' list (e.g. the mission file); '' = none
    wait_for_commands: 0.0                      # realtime/sim: before the clock starts, wait up to this many wall seconds until every controlled channel has a matched command publisher (lockstep always waits, lockstep_timeout)
    command_sources: ["cmd/propeller=speed_controller", "cmd/rudder=heading_controller", "cmd/stern_plane=depth_controller", "cmd/bow_planes=depth_controller"]  # the only publishers whose commands are used, 'topic=node[|node]'; others are reported (ERROR on /diagnostics) and ignored
    max_command_rate_hz: 50.0                   # commands per publisher and channel beyond this average rate on the plant clock (burst 100) are dropped and reported, Hz
    command_max_age: 2.0                        # realtime: commands stamped more than this before the plant clock are refused; in every mode one stamped after it (lockstep: more than this after the instant) is refused, s
    best_effort_commands: false                 # subscribe the commands BEST_EFFORT (controllers across a lossy link; not with lockstep)
    initial_speed: 1.0                          # initial surge speed, m/s (> 0)
    initial_depth: 10.0                         # initial depth, m, positive down
    initial_heading: 0.0                        # initial heading, rad clockwise from north
    initial_shaft_speed: -1.0                   # initial propeller speed, rad/s; < 0 = the speed that holds initial_speed
    water_density: 1025.0                       # water density for the pressure sensor, kg/m^3
    atmospheric_pressure: 101325.0              # atmospheric pressure at the surface, Pa
    sea_floor_depth: 60.0                       # depth of the flat sea floor, m
    dvl_min_altitude: 0.5                       # DVL minimum bottom-track altitude, m
    dvl_max_altitude: 90.0                      # DVL maximum bottom-track altitude, m
    magnetic_declination: 0.0                   # magnetic declination, rad, east positive
    pressure_offset: [0.0, 0.0, 0.0]            # pressure port position, m, body FRD
    dvl_offset: [0.0, 0.0, 0.0]                 # DVL position, m, body FRD
    topic_namespace: ""                         # prefix for all topics; empty = the node namespace
    world_frame: "map"                          # frame of ground-truth odometry (ENU)
    base_frame: "base_link"                     # vehicle body frame (FLU)
