# A small example with 'reached' end conditions: dive, then fly a box at constant depth.
#
# Each side is one leg whose end condition is "heading within 3 deg of the setpoint
# for 60 s": the turn itself takes part of the leg, then the vehicle runs straight for
# the dwell (about 90 m at 1.5 m/s). A leg that does not get there before its timeout
# fails the mission, and the vehicle holds that leg's setpoints.
#
# Units: speed m/s; heading deg, compass heading clockwise from north; depth m,
# positive down. 'hold' keeps the previous leg's setpoint.
# Format: see utm_auv_control/mission.py.

name: square
description: "Dive to 15 m, then a box of four sides (east, south, west, north)"

legs:
  - name: dive
    speed: {m_s: 1.5}
    heading: {deg: 0}
    depth: {m: 15}
    end:
      reached:
        tolerance: {speed_m_s: 0.1, depth_m: 0.5}
        dwell_s: 10            # steady at 15 m and 1.5 m/s for 10 s
        timeout_s: 180

  - name: east
    speed: hold
    heading: {deg: 90}
    depth: hold
    end:
      reached: {tolerance: {heading_deg: 3}, dwell_s: 60, timeout_s: 150}

  - name: south
    speed: hold
    heading: {deg: 180}
    depth: hold
    end:
      reached: {tolerance: {heading_deg: 3}, dwell_s: 60, timeout_s: 150}

  - name: west
    speed: hold
    heading: {deg: 270}
    depth: hold
    end:
      reached: {tolerance: {heading_deg: 3}, dwell_s: 60, timeout_s: 150}

  - name: north
    speed: hold
    heading: {deg: 0}          # the tolerance check wraps across north (359 deg = -1 deg)
    depth: hold
    end:
      reached: {tolerance: {heading_deg: 3}, dwell_s: 60, timeout_s: 150}
