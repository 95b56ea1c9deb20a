"""A constant-velocity Kalman filter on a position on the floor, with gating.

State ``s = (x, y, vx, vy)`` (metres, m/s). Between measurements the velocity is constant up to white
acceleration noise of spectral density ``q`` (m²/s³): over ``dt`` seconds

    s⁻ = F s,  F = [[I, dt·I], [0, I]],
    P⁻ = F P Fᵀ + Q,  Q = q · [[dt³/3·I, dt²/2·I], [dt²/2·I, dt·I]]

(Bar-Shalom, Li & Kirubarajan 2001, §6.2: the discretised continuous white-noise acceleration model).
A measurement ``z`` of the position with covariance ``R`` has innovation ``ν = z − H s⁻`` (``H = [I 0]``)
with covariance ``S = H P⁻ Hᵀ + R``; it is accepted when its squared Mahalanobis distance ``νᵀ S⁻¹ ν``
is within the gate (9.21: 99 % of a 2-D Gaussian) — a jump the motion model cannot explain is rejected
instead of dragging the track to it — and then ``K = P⁻ Hᵀ S⁻¹``, ``s = s⁻ + K ν``,
``P = (I − K H) P⁻`` (Joseph form, which stays symmetric positive definite).
"""

import numpy as np

GATE_99 = 9.21  # χ²(2) at 99 %


class ConstantVelocityKalman:
    """The filter of the module docstring.

    **Arguments:** ``position``: the first measurement ``(2,)``; ``position_sigma``: its standard
    deviation (m); ``q``: acceleration noise (m²/s³); ``velocity_sigma``: the initial velocity's standard
    deviation (m/s).

    **Attributes:** ``x``: the state ``(4,)``; ``P``: its covariance ``(4, 4)``.
    """

    def __init__(self, position, position_sigma: float, q: float = 1.0, velocity_sigma: float = 1.0):
        self.x = np.array([position[0], position[1], 0.0, 0.0], float)
        self.P = np.diag([position_sigma**2] * 2 + [velocity_sigma**2] * 2)
        self.q = float(q)

    @property
    def position(self) -> np.ndarray:
        return self.x[:2].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.x[2:].copy()

    def predict(self, dt: float) -> None:
        """Move the state ``dt`` seconds ahead."""
        dt = max(float(dt), 0.0)
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q = self.q
        Q = np.zeros((4, 4))
        Q[:2, :2] = np.eye(2) * q * dt**3 / 3
        Q[:2, 2:] = Q[2:, :2] = np.eye(2) * q * dt**2 / 2
        Q[2:, 2:] = np.eye(2) * q * dt
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def mahalanobis2(self, z, R) -> float:
        """``νᵀ S⁻¹ ν`` of measurement ``z`` ``(2,)`` with covariance ``R`` ``(2, 2)``."""
        nu = np.asarray(z, float) - self.x[:2]
        S = self.P[:2, :2] + R
        return float(nu @ np.linalg.solve(S, nu))

    def update(self, z, R, gate: float = GATE_99) -> bool:
        """Fold in measurement ``z`` unless it lies outside ``gate``; whether it was accepted."""
        if self.mahalanobis2(z, R) > gate:
            return False
        H = np.zeros((2, 4))
        H[0, 0] = H[1, 1] = 1.0
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (np.asarray(z, float) - H @ self.x)
        I_KH = np.eye(4) - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T
        return True

    def transform(self, R2: np.ndarray, t2: np.ndarray) -> None:
        """Express the state in another floor frame: ``p' = R2 p + t2``, ``v' = R2 v``."""
        A = np.zeros((4, 4))
        A[:2, :2] = A[2:, 2:] = R2
        self.x = A @ self.x + np.concatenate([t2, np.zeros(2)])
        self.P = A @ self.P @ A.T
