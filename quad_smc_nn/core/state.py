"""
The paper's 12-state ``x = (phi, phi', theta, theta', psi, psi', x, x', y, y', z, z')``.

Named indices, so that code outside the model's own equations reads ``state[Z]``
rather than ``state[10]``: world frame z up, ZYX Euler angles (SPEC 4).
"""

STATE_NAMES = ('phi', 'phi_dot', 'theta', 'theta_dot', 'psi', 'psi_dot',
               'x', 'x_dot', 'y', 'y_dot', 'z', 'z_dot')
STATE_SIZE = len(STATE_NAMES)
(PHI, PHI_DOT, THETA, THETA_DOT, PSI, PSI_DOT,
 X, X_DOT, Y, Y_DOT, Z, Z_DOT) = range(STATE_SIZE)
ANGLES = (PHI, THETA, PSI)
EULER_RATES = (PHI_DOT, THETA_DOT, PSI_DOT)
POSITION = (X, Y, Z)
VELOCITY = (X_DOT, Y_DOT, Z_DOT)


def position(state):
    """Return the (x, y, z) position of a state, world frame."""
    return state[X], state[Y], state[Z]


def velocity(state):
    """Return (x', y', z') of a state (world frame)."""
    return state[X_DOT], state[Y_DOT], state[Z_DOT]


def angles(state):
    """Return the ZYX Euler angles of a state: phi, theta and psi."""
    return state[PHI], state[THETA], state[PSI]


def euler_rates(state):
    """Return (phi', theta', psi') of a state."""
    return state[PHI_DOT], state[THETA_DOT], state[PSI_DOT]
