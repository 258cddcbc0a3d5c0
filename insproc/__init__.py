"""insproc: a post-processor for inertial navigation logs.

Glossary (Groves, "Navigation using Inertial Sensors", IEEE AESS Systems Magazine 2015, and
"Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems", 2nd ed. 2013)

Frames
    i   Earth-centred inertial (ECI); coincides with e at the reference epoch
    e   Earth-centred Earth-fixed (ECEF), WGS84
    n   local navigation frame: north, east, down (NED) at the body position
    b   body frame: forward, right, down (FRD) IMU axes
    s   sensor frame of a foreign log, before the mounting rotation C_s_b
Names
    C_b_n         coordinate transformation matrix from b to n (v_n = C_b_n @ v_b)
    omega_ib_b    angular rate of b w.r.t. i, resolved in b [rad/s]
    f_ib_b        specific force of b w.r.t. i, resolved in b [m/s^2]
    v_eb_n        velocity of b w.r.t. e, resolved in n [m/s]
    r_eb_e        position of b w.r.t. e, resolved in e [m]
    L_b, lambda_b, h_b   geodetic latitude [rad], longitude [rad], ellipsoidal height [m]
    alpha_ib_b, upsilon_ib_b   attitude [rad] and specific-force [m/s] increments
    l_ba_b        lever arm from b to a GNSS antenna a, resolved in b [m]
Units
    SI everywhere inside the code (rad, m, s, T); degrees and datasheet units exist only at
    the file and screen edges, with the unit in the name (roll_deg, gyro_bias_deg_per_h).
Quaternions
    scalar first, q_b_n corresponds to C_b_n.
"""

__version__ = "0.4.0"
