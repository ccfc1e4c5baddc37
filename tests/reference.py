"""An independent, branch-by-branch transcription of the paper's printed equations (4.4)-(4.13).

Plain numpy, scalar, one ``if`` per printed branch, written from the equations as printed (not
from the package's signed-square form). Used as the reference in ``test_transcription.py``.
"""

import math


def sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def u_R_printed(u, n, *, D_P, w_T, zeta, K_m, eta, C_T, uplift=1.0):
    eps = math.atan2((1.0 - w_T) * u, 0.7 * math.pi * n * D_P)  # (4.2), four-quadrant
    s = math.sin(eps)
    S2 = (0.7 * math.pi * n * D_P) ** 2 + ((1.0 - w_T) * u) ** 2
    if u >= 0 and n >= 0:  # quadrant 1, (4.4)
        inner = (1 - K_m / zeta) * s + K_m / zeta * math.sqrt(s * s + C_T)
        return zeta * math.sqrt((eta * inner**2 + (1 - eta) * s * s) * S2)
    aC = abs(C_T)
    R = math.sqrt(s * s + aC)
    if u >= 0 and n < 0:  # quadrant 2, (4.5)-(4.8)
        u_RP = ((zeta + 1 - K_m) * s - (1 - K_m) * R) * math.sqrt(S2)  # (4.8)
        inner = (1 + (1 - K_m) / zeta) * s - (1 - K_m) / zeta * R
        if abs((zeta + 1 - K_m) * s - (1 - K_m) * R) >= zeta * math.sqrt((1 - eta) / eta) * abs(s):  # (4.5)
            return zeta * sign(u_RP) * math.sqrt((eta * inner**2 + sign(u_RP) * (1 - eta) * s * s) * S2)  # (4.6)
        return zeta * math.sqrt((sign(u_RP) * eta * inner**2 + (1 - eta) * s * s) * S2)  # (4.7)
    if u < 0 and n <= 0:  # quadrant 3, (4.9)
        inner = -s + (1 - K_m) / zeta * (R + s)
        return -zeta * math.sqrt((eta * inner**2 + (1 - eta) * s * s) * S2)
    # quadrant 4, (4.10)-(4.13), with the vortex-ring uplift multiplying K_m (sec. 4.4.3)
    K = K_m * uplift
    u_RP = ((zeta + K) * s + K * R) * math.sqrt(S2)  # (4.13)
    inner = (1 + K / zeta) * s + K / zeta * R
    if abs((zeta + K) * s + K * R) >= zeta * math.sqrt((1 - eta) / eta) * abs(s):  # (4.10)
        return zeta * sign(u_RP) * math.sqrt((eta * inner**2 - sign(u_RP) * (1 - eta) * s * s) * S2)  # (4.11)
    return -zeta * math.sqrt(abs(sign(u_RP) * eta * inner**2 - (1 - eta) * s * s) * S2)  # (4.12)
