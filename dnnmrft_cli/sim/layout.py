"""Named slots of the simulator's arrays: what every index of the kernel's vectors means.

The compiled kernel keeps a vehicle in flat float arrays (numba works best on those).
Each slot has a name here; the kernel and :mod:`dnnmrft_cli.sim.flight` index by these
names, never by bare numbers. Module-level integers are compile-time constants to numba.

* ``P_*``: the parameter vector of a vehicle (one per payload state).
* ``C_*``: the controller vector (kp, ki, kd of each loop; then ``k_b``, ``a_g``, tilt).
* ``X_*``: the rigid-body state (position, velocity, quaternion, body rates, rotors)
  followed by the Adams-Bashforth history. The first :data:`NHIST` slots are also the
  layout of the ring of past states the sensors read.
* ``S_*``: the controller/sensor store.
* ``R_*``: a row of the reference (one per outer tick).
* ``D_*``: the divisions vector (rates as step counts).
* ``F_*``: a fan jet.
* ``L_*``: the columns of a log row (:data:`LOG_COLUMNS`).
* ``ST_*``: vehicle status codes (:data:`STATUS`).
* ``OV_*``: override codes of the MRFT switch (``loops.Loop.override_code``).
"""

from __future__ import annotations

from dnnmrft_cli.loops import LOOPS

# -- parameter vector (per vehicle, per payload state) -----------------------------------------
P_MASS, P_MLAT, P_JX, P_JY, P_JZ, P_FMAX, P_ARM_R, P_ARM_P, P_CTAU = range(9)
P_TPROP, P_TAU_MOT, P_DX, P_DY, P_DZ, P_LX, P_LY, P_LZ = range(9, 17)
P_TAU_ATT, P_TAU_POS, P_N_ATT, P_N_RATE, P_N_POS, P_N_VEL, P_G = range(17, 24)
NPAR = 24

# -- controller vector: kp, ki, kd of x, y, z (u_thrust units), roll, pitch, yaw ---------------
C_X, C_Y, C_Z, C_ROLL, C_PITCH, C_YAW = 0, 3, 6, 9, 12, 15
#: Offsets of a loop's gains from its first slot.
KP, KI, KD = 0, 1, 2
C_KB, C_AG, C_TILT = 18, 19, 20
NCTL = 21

# -- rigid-body state ----------------------------------------------------------------------------
X_PX, X_PY, X_PZ = 0, 1, 2  # position, world [m]
X_VX, X_VY, X_VZ = 3, 4, 5  # velocity, world [m/s]
X_QW, X_QX, X_QY, X_QZ = 6, 7, 8, 9  # attitude quaternion (body to world)
X_WX, X_WY, X_WZ = 10, 11, 12  # body rates p, q, r [rad/s]
X_ROTOR = 13  # rotor thrust fractions (4)
#: Slots integrated by the body's ODE (position to body rates), and kept in the ring.
NBODY = 13
NHIST = NBODY
X_PREV = 17  # body derivative of the previous step (NBODY), for Adams-Bashforth 2
X_HAVE_PREV = X_PREV + NBODY  # 1 once X_PREV is valid
NSTATE = X_HAVE_PREV + 1

# -- controller/sensor store ---------------------------------------------------------------------
S_INT = 0  # position error integral, world (3)
S_RC = 3  # commanded frame, row-major (9)
S_UT = 12  # collective command
S_ACC = 13  # commanded acceleration, world (3)
S_PS = 16  # last position sample: p (3), v (3)
S_TS = 22  # time of the last position sample
S_PEST = 23  # position estimate (3), velocity estimate (3)
S_RATE = 32  # measured body rates (3)
S_ERR = 35  # error of the overridden channel at the last measurement
S_MEAS_AT = 36  # physics step of the last measurement
S_UCMD = 37  # u_thrust, u_roll, u_pitch, u_yaw (4)
S_SAT = 41  # physics steps with a saturated rotor
S_SATLOG = 42  # a rotor saturated since the last log row
S_FAIL_T = 43  # time of failure
S_HOVER_C = 44  # initial rotor command
S_RB = 45  # measured attitude, row-major rotation matrix (9)
NSTORE = 54

# -- reference row (one per outer tick) ----------------------------------------------------------
R_PX, R_PY, R_PZ = 0, 1, 2  # position [m]
R_VX = 3  # velocity (3) [m/s]
R_AX = 6  # acceleration (3) [m/s^2]
R_YAW, R_COS_YAW, R_SIN_YAW = 9, 10, 11
NREF = 12

# -- divisions: physics steps per inner tick, inner ticks per outer tick, ... -------------------
D_INNER, D_OUTER, D_POSITION, D_LOG = 0, 1, 2, 3

# -- a fan jet: centre (3), unit direction (3), speed, jet radius ---------------------------------
F_CENTRE, F_DIRECTION, F_SPEED, F_RADIUS = 0, 3, 6, 7
NFAN = 8

# -- vehicle status ------------------------------------------------------------------------------
ST_OK, ST_DIVERGED, ST_GROUND, ST_TILT, ST_NONFINITE = 0, 1, 2, 3, 4
#: Vehicle status codes.
STATUS = {
    ST_OK: "ok",
    ST_DIVERGED: "diverged",
    ST_GROUND: "ground contact",
    ST_TILT: "tilt beyond 80 deg",
    ST_NONFINITE: "non-finite",
}

# -- MRFT switch -----------------------------------------------------------------------------------
_CODES = {loop.name: loop.override_code for loop in LOOPS}
OV_NONE = 0
OV_ROLL, OV_PITCH, OV_YAW = _CODES["roll"], _CODES["pitch"], _CODES["yaw"]
OV_ALTITUDE, OV_X, OV_Y = _CODES["altitude"], _CODES["x"], _CODES["y"]
#: An override code plus this adds the value to the command instead of replacing it.
OV_ADD = 10

# -- log rows ------------------------------------------------------------------------------------
#: Columns of a log row.
LOG_COLUMNS = (
    "t",
    "x", "y", "z", "roll", "pitch", "yaw",
    "x_ref", "y_ref", "z_ref", "yaw_ref_traj",
    "roll_ref", "pitch_ref", "yaw_ref",
    "u_thrust", "u_roll", "u_pitch", "u_yaw",
    "a_x", "a_y", "a_z",
    "mrft",
    "true_x", "true_y", "true_z", "true_vx", "true_vy", "true_vz",
    "true_roll", "true_pitch", "true_yaw",
    "saturated",
)  # fmt: skip
NLOG = len(LOG_COLUMNS)
L_T = LOG_COLUMNS.index("t")
L_POS = LOG_COLUMNS.index("x")  # estimated position (3)
L_ATT = LOG_COLUMNS.index("roll")  # measured roll, pitch, yaw (3)
L_POS_REF = LOG_COLUMNS.index("x_ref")  # (3)
L_YAW_REF_TRAJ = LOG_COLUMNS.index("yaw_ref_traj")
L_ATT_REF = LOG_COLUMNS.index("roll_ref")  # commanded roll, pitch, yaw (3)
L_UCMD = LOG_COLUMNS.index("u_thrust")  # u_thrust, u_roll, u_pitch, u_yaw (4)
L_ACC = LOG_COLUMNS.index("a_x")  # commanded acceleration (3)
L_MRFT = LOG_COLUMNS.index("mrft")
L_TRUE_POS = LOG_COLUMNS.index("true_x")  # (3)
L_TRUE_VEL = LOG_COLUMNS.index("true_vx")  # (3)
L_TRUE_ATT = LOG_COLUMNS.index("true_roll")  # (3)
L_SATURATED = LOG_COLUMNS.index("saturated")
#: Log column of the command each override code replaces.
COMMAND_COLUMN = {
    OV_ROLL: LOG_COLUMNS.index("u_roll"),
    OV_PITCH: LOG_COLUMNS.index("u_pitch"),
    OV_YAW: LOG_COLUMNS.index("u_yaw"),
    OV_ALTITUDE: LOG_COLUMNS.index("u_thrust"),
    OV_X: LOG_COLUMNS.index("a_x"),
    OV_Y: LOG_COLUMNS.index("a_y"),
}
