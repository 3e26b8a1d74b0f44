"""Layout of the parameter vector and the scene identifiers shared by kernels and scenes.

Kernels take parameters as a float64 vector so that a new grid point never recompiles.
"""

from __future__ import annotations

PRESCRIBED = 0  # hub speed given by the profile of eq. (27); state (c, e | c', e')
TORQUE = 1  # hub free, torque of eq. (28); state (theta, c, e | gamma, c', e')

P_AMP = 0  # gamma0 (prescribed) or E0 (torque)
P_T = 1  # duration T of one phase of the profile / of the torque pulse
P_DELTA = 2  # eccentricity r0 / L
P_JEFF = 3  # torque: eta_H + eta_1 + delta^2 (m_t - a^T M^-1 a), coefficient of gamma'
N_PARAMS = 4
