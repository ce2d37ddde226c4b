"""The messages the plant publishes, built from the runtime's samples and states
(plant_runtime.py): pure functions of their arguments, no node, no publisher.

Stamps are absolute integer nanoseconds (the node adds its clock base to the plant
time). Frames: the sensor messages name the sensor's frame (``base_frame`` for
compass, gyro and inclinometer; ``pressure_link``, ``dvl_link``, ``propeller``);
sensor_msgs/Imu and the DVL are FLU (REP-103), odometry ``world_frame`` ENU ->
``base_frame`` FLU (REP-105), converted from the model's NED/FRD state here. Variances
are the sensor's white-noise variance (0 with its noise off); REP-145 "not provided"
(covariance[0] = -1) for the Imu orientation and linear acceleration and for the DVL
velocity without bottom lock.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, Imu
from utm_auv_msgs.msg import (CompassHeading, DvlVelocity, FinAngles, Inclinometer,
                              PropellerSpeed)

from utm_auv_common.diagnostics import diagnostic_array
from utm_auv_common.stamps import set_stamp

from . import frames
from .vehicle_model import DBP, DBS, DR, DS, P, PHI, PSI, Q, R, THETA, U, V, W, X, Y, Z

SENSOR_FRAMES = {'pressure': 'pressure_link', 'dvl': 'dvl_link', 'propeller': 'propeller'}
"""The frame of each sensor message that is not on the vehicle body frame."""
HARDWARE_ID = 'utm_auv_sim'


def stamp(ns: int) -> Time:
    return set_stamp(Time(), ns)


def clock(stamp_ns: int) -> Clock:
    return Clock(clock=stamp(stamp_ns))


def _header(m, stamp_ns: int, frame_id: str):
    m.header.stamp = stamp(stamp_ns)
    m.header.frame_id = frame_id
    return m


def compass(heading: float, variance: float, stamp_ns: int, frame_id: str) -> CompassHeading:
    """Magnetic heading, rad [0, 2 pi) clockwise from north."""
    return _header(CompassHeading(heading=heading, heading_variance=variance, magnetic=True),
                   stamp_ns, frame_id)


def gyro(rate_flu: tuple, variance: float, stamp_ns: int, frame_id: str) -> Imu:
    """Body rates (x, y, z) rad/s FLU; orientation and acceleration not provided."""
    m = Imu()
    m.header.frame_id = frame_id
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = rate_flu
    m.angular_velocity_covariance[0] = m.angular_velocity_covariance[4] = \
        m.angular_velocity_covariance[8] = variance
    m.orientation_covariance[0] = -1.0          # REP-145: not provided
    m.linear_acceleration_covariance[0] = -1.0  # REP-145: not provided
    m.header.stamp = stamp(stamp_ns)
    return m


def inclinometer(pitch_roll: tuple, variance: float, stamp_ns: int,
                 frame_id: str) -> Inclinometer:
    """(pitch nose up +, roll starboard down +), rad."""
    pitch, roll = pitch_roll
    return _header(Inclinometer(pitch=pitch, roll=roll, pitch_variance=variance,
                                roll_variance=variance), stamp_ns, frame_id)


def pressure(pascal: float, variance: float, stamp_ns: int,
             frame_id: str = SENSOR_FRAMES['pressure']) -> FluidPressure:
    """Absolute pressure, Pa."""
    return _header(FluidPressure(fluid_pressure=pascal, variance=variance), stamp_ns,
                   frame_id)


def dvl(velocity_flu: tuple | None, altitude: float, stamp_ns: int,
        frame_id: str = SENSOR_FRAMES['dvl'], dropout: bool = False) -> DvlVelocity:
    """Velocity over ground (x, y, z) m/s FLU and altitude m; ``None``: no valid
    measurement (NaN velocity and altitude, covariance[0] = -1), status DROPOUT with
    ``dropout``, else NO_BOTTOM_LOCK."""
    m = DvlVelocity(bottom_lock=velocity_flu is not None)
    m.status = (DvlVelocity.STATUS_OK if velocity_flu is not None
                else DvlVelocity.STATUS_DROPOUT if dropout else DvlVelocity.STATUS_NO_BOTTOM_LOCK)
    m.header.frame_id = frame_id
    if velocity_flu is not None:
        m.velocity.x, m.velocity.y, m.velocity.z = velocity_flu
        m.altitude = altitude
    else:
        m.velocity.x = m.velocity.y = m.velocity.z = math.nan
        m.altitude = math.nan
        m.velocity_covariance[0] = -1.0
    m.header.stamp = stamp(stamp_ns)
    return m


def propeller(rad_s: float, stamp_ns: int,
              frame_id: str = SENSOR_FRAMES['propeller']) -> PropellerSpeed:
    """Shaft speed, rad/s, + ahead."""
    return _header(PropellerSpeed(angular_velocity=rad_s), stamp_ns, frame_id)


def sensor(sample, stamp_ns: int, base_frame: str):
    """The message of a plant_runtime.SensorSample (stamped ``stamp_ns``)."""
    name, v = sample.name, sample.value
    if name == 'compass':
        return compass(v, sample.variance, stamp_ns, base_frame)
    if name == 'gyro':
        return gyro(v, sample.variance, stamp_ns, base_frame)
    if name == 'inclinometer':
        return inclinometer(v, sample.variance, stamp_ns, base_frame)
    if name == 'pressure':
        return pressure(v, sample.variance, stamp_ns)
    if name == 'dvl':
        return dvl(v, sample.altitude, stamp_ns, dropout=sample.dropout)
    if name == 'propeller':
        return propeller(v, stamp_ns)
    raise ValueError(f'no message for sensor {name!r}')


def odometry(state, stamp_ns: int, world_frame: str, base_frame: str) -> Odometry:
    """Ground truth: NED position and zyx Euler angles -> ENU pose, FRD body velocities
    -> FLU twist (in the child frame)."""
    x = state
    odom = Odometry()
    odom.header.stamp = stamp(stamp_ns)
    odom.header.frame_id = world_frame
    odom.child_frame_id = base_frame
    pos = frames.ned_to_enu(x[X], x[Y], x[Z])
    odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = pos
    o = odom.pose.pose.orientation
    o.x, o.y, o.z, o.w = frames.orientation_enu_flu(x[PHI], x[THETA], x[PSI])
    tw = odom.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = frames.frd_to_flu(x[U], x[V], x[W])
    tw.angular.x, tw.angular.y, tw.angular.z = frames.frd_to_flu(x[P], x[Q], x[R])
    return odom


def fin_angles(state, stamp_ns: int, frame_id: str) -> FinAngles:
    """The actual (lagged, saturated) fin angles, rad."""
    x = state
    return _header(FinAngles(rudder=x[DR], stern_plane=x[DS], bow_plane_port=x[DBP],
                             bow_plane_starboard=x[DBS]), stamp_ns, frame_id)


def diagnostics(stamp_ns: int, level: bytes, name: str, message: str, values: dict,
                hardware_id: str = HARDWARE_ID) -> DiagnosticArray:
    """The plant's report (``utm_auv_common.diagnostics``, hardware_id utm_auv_sim)."""
    return diagnostic_array(stamp_ns, level, name, message, values, hardware_id)
