# NPS AUV II (Healey & Lienard 1993, IEEE J. Oceanic Eng. 18(3):327-339) as implemented
# in Fossen's MSS, CRAFT/AUV/models/npsauv.m (commit 736a3d12, "mss_head"; MIT licence).
# The numbers were transcribed from the project's reference notes on that file; no code
# was copied. Hydrodynamic derivatives are nondimensional (prime system, length L,
# density rho, velocities kept explicit: r2 = rho/2 L^2 ... r5 = rho/2 L^5).
# Body frame x forward, y starboard, z down (FRD), earth frame NED, origin at mid-length,
# CB at the origin.
#
# Units in the keys: every dimensional constant carries its unit as the suffix of its
# key, e.g. L_m (m), g_m_s2 (m/s^2), rho_kg_m3 (kg/m^3), W_N (N), mass_kg (kg), Ix_kg_m2
# (kg m^2, a moment of inertia), guard_m_s (m/s), eta_coefficient_m_rad (m/rad),
# Ct_coefficient_per_m2 (1/m^2), time_constant_s (s), fin_limit_deg (deg),
# propeller_limit_rpm (rpm); the model converts them to SI (rad, rad/s). A key without
# its unit (L: 5.3) is refused with the key it needs. Bare numbers are dimensionless:
# the hydrodynamic derivatives (nondimensional, prime system), the drag coefficients
# Cdy, Cdz and Cd0, the strip count and the variant switches.
#
# A different vehicle (e.g. the UTM-AUV once its coefficients exist) is a new file
# with the same keys: nothing in the code is specific to this data set.

name: nps_auv2
description: "NPS AUV II, 5.3 m, 5.44 t swimmer delivery vehicle (Healey & Lienard 1993)"

constants:
  L_m: 5.3          # length (also the reference length of the prime system)
  g_m_s2: 9.81
  rho_kg_m3: 1025.0   # legacy MSS and the 1993 paper era used 1000
  W_N: 53400.0      # weight; mass = W/g = 5443.4 kg
  B_N: 53400.0      # buoyancy (neutrally buoyant)
  mass_kg: null     # null = W/g (mss_head). The legacy file uses 5454.54.
  r_g_m: [0.0, 0.0, 0.061]   # CG in body axes (0.061 m below CB)
  r_b_m: [0.0, 0.0, 0.0]     # CB in body axes
  Ix_kg_m2: 2038.0
  Iy_kg_m2: 13587.0
  Iz_kg_m2: 13587.0
  Ixy_kg_m2: -13.58   # products of inertia; I_g = [Ix -Ixy -Ixz; -Ixy Iy -Iyz; -Ixz -Iyz Iz]
  Iyz_kg_m2: -13.58
  Ixz_kg_m2: -13.58

hydrodynamics:      # nondimensional derivatives, names as in the MSS source
  # surge
  Xpp: 7.0e-3
  Xqq: -1.5e-2
  Xrr: 4.0e-3
  Xpr: 7.5e-4
  Xudot: -7.6e-3
  Xwq: -2.0e-1
  Xvp: -3.0e-3
  Xvr: 2.0e-2
  Xqds: 2.5e-2
  Xqdb2: -1.3e-3
  Xrdr: -1.0e-3
  Xvv: 5.3e-2
  Xww: 1.7e-1
  Xvdr: 1.7e-3
  Xwds: 4.6e-2
  Xwdb2: 0.5e-2
  Xdsds: -1.0e-2
  Xdrdr: -1.0e-2
  Xqdsn: 2.0e-3
  Xwdsn: 3.5e-3
  Xdsdsn: -1.6e-3
  # sway
  Ypdot: 1.2e-4
  Yrdot: 1.2e-3
  Ypq: 4.0e-3
  Yqr: -6.5e-3
  Yvdot: -5.5e-2
  Yp: 3.0e-3
  Yr: 3.0e-2
  Yvq: 2.4e-2
  Ywp: 2.3e-1
  Ywr: -1.9e-2
  Yv: -1.0e-1
  Yvw: 6.8e-2
  Ydr: 2.7e-2
  # heave
  Zqdot: -6.8e-3
  Zpp: 1.3e-4
  Zpr: 6.7e-3
  Zrr: -7.4e-3
  Zwdot: -2.4e-1
  Zq: -1.4e-1
  Zvp: -4.8e-2
  Zvr: 4.5e-2
  Zw: -3.0e-1
  Zvv: -6.8e-2
  Zds: -7.3e-2
  Zdb2: -1.3e-2
  Zqn: -2.9e-3
  Zwn: -5.1e-3
  Zdsn: -1.0e-2
  # roll
  Kpdot: -1.0e-3
  Krdot: -3.4e-5
  Kpq: -6.9e-5
  Kqr: 1.7e-2
  Kvdot: 1.2e-4
  Kp: -1.1e-2
  Kr: -8.4e-4
  Kvq: -5.1e-3
  Kwp: -1.3e-4
  Kwr: 1.4e-2
  Kv: 3.1e-3
  Kvw: -1.9e-1
  Kdb2: 0.0
  Kpn: -5.7e-4
  Kprop: 0.0        # enters as r3*Kprop*u_r^2 (zero here)
  # pitch
  Mqdot: -1.7e-2
  Mpp: 5.3e-5
  Mpr: 5.0e-3
  Mrr: 2.9e-3
  Mwdot: -6.8e-3
  Muq: -6.8e-2
  Mvp: 1.2e-3
  Mvr: 1.7e-2
  Muw: 1.0e-1
  Mvv: -2.6e-2
  Mds: -4.1e-2
  Mdb2: 3.5e-3
  Mqn: -1.6e-3
  Mwn: -2.9e-3
  Mdsn: -5.2e-3
  # yaw
  Npdot: -3.4e-5
  Nrdot: -3.4e-3
  Npq: -2.1e-2
  Nqr: 2.7e-3
  Nvdot: 1.2e-3
  Np: -8.4e-4
  Nr: -1.6e-2
  Nvq: -1.0e-2
  Nwp: -1.7e-2
  Nwr: 7.4e-3
  Nv: -7.4e-3
  Nvw: -2.7e-2
  Ndr: -1.3e-2
  Nprop: 0.0        # enters as r3*Nprop*u_r^2 (zero here)

cross_flow_drag:    # strip theory over the hull, MSS head
  Cdy: 0.5
  Cdz: 0.6
  Hx_m: 0.53        # average height of the submerged body
  Bx_m: 0.53        # average width
  stations: 11      # x_k = -L/2 + k L/10, each with weight L/10 (integrates over 1.1 L, as MSS)
  guard_m_s: 1.0e-6   # added to the cross-flow speed to avoid 0/0

propulsion:
  Cd0: 0.00385      # hull drag / thrust coefficient; Xprop = Cd0 (|eta| eta - 1), eta = 0.012 n/u
  eta_coefficient_m_rad: 0.012   # advance-ratio scale: eta = c n / u is dimensionless for
                                 # n in rad/s and u in m/s, so c is in m/rad
  Ct_coefficient_per_m2: 0.008   # thrust coefficient Ct = c L^2 |eta| eta / 2 (MSS), which is
                                 # dimensionless for L in m, so c is in 1/m^2
  guard_m_s: 1.0e-10   # added to u in eta = 0.012 n / (u + guard)

actuators:
  time_constant_s: 0.1     # first-order lag shared by all five channels (MSS head)
  fin_limit_deg: 20.0      # rudder, stern plane, both bow planes: +-20 deg
  fin_rate_limit_deg_s: 40.0   # fin servo slew rate the plant applies (a typical small-AUV
                               # fin drive); 0 or null: none, as in MSS (not in the model)
  propeller_limit_rpm: 1500.0

# The sea surface (not in MSS): near the surface the buoyancy is that of the submerged
# part of a circular hull section of this diameter, centred at the vehicle's depth
# (utm_auv_sim/vehicle_model.py, submerged_fraction). enabled: false keeps the whole
# buoyancy at any depth, above the water too, as MSS does.
sea_surface:
  enabled: true
  hull_diameter_m: 0.53    # the hull's diameter (cross_flow_drag Hx and Bx)

# Model variant. The defaults are the physically consistent equations (Newton-Euler
# rigid-body signs, as in the 2019 MSS file, the 1994 GNC toolbox and textbook
# derivations). mss_head_signs: true reproduces the two sign regressions of the
# newest MSS file exactly: +mass*(v p - u q + ...) in heave and -(Iz-Ix) p r in pitch.
variant:
  mss_head_signs: false
  crossflow_heave_sign: -1.0   # -1: drag opposes heave (MSS since 2025-06); +1 reproduces older MSS
