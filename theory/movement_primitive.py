r"""A one-dimensional discrete movement primitive (DMP) and the return of its trajectory.

The primitive (Ijspeert, Nakanishi, Hoffmann, Pastor & Schaal 2013) is a critically damped
spring toward the goal :math:`g`, pushed by a forcing term that a phase variable :math:`x`
switches off:

.. math::

    \tau\dot z = \alpha_z(\beta_z(g - y) - z) + f(x), \qquad \tau\dot y = z, \qquad
    \tau\dot x = -\alpha_x x, \qquad
    f(x) = \frac{\sum_i\psi_i(x)\,w_i}{\sum_i\psi_i(x)}\,x\,(g - y_0),

with Gaussian basis functions :math:`\psi_i(x) = \exp(-h_i(x - c_i)^2)`, centres
:math:`c_i = e^{-\alpha_x i/(n-1)}` spread evenly in time and widths :math:`h_i = 1/(c_{i+1} -
c_i)^2` (the last repeats its neighbour's). Integrated by explicit Euler with step ``dt`` from
:math:`y = y_0`, :math:`z = 0`, :math:`x = 1` over ``duration``; :math:`y_t` is the position
after step :math:`t`.

Linear response. The forcing term does not depend on :math:`y` or :math:`z`, so every Euler
step is affine in the weights and so is the whole trajectory: :math:`y = a + \Phi w`, with
:math:`a` the trajectory of :math:`w = 0` and :math:`\Phi`'s column :math:`i` the response to
:math:`w = e_i` minus :math:`a`. :class:`MovementPrimitive` computes :math:`a` and :math:`\Phi`
once (``n + 1`` integrations) and evaluates any batch of weights by one matrix product;
:meth:`MovementPrimitive.integrate` integrates directly, for the cross-check.

Return. :math:`R(w) = \frac1T\sum_t\exp(-\lvert g - y_t\rvert)`, in :math:`(0, 1]`: the
surrogate task of Kober's public sample code for PoWER (Kober & Peters 2011), as described in
its documentation (10 basis functions, ``dt = 0.005``, duration 1, goal 1); the code itself
was not used, and the gains here (:math:`\alpha_z = 25`, :math:`\beta_z = \alpha_z/4`,
:math:`\alpha_x = 8`) are the customary ones of the DMP literature, not necessarily its.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from theory.errors import InvalidArgumentError
from theory.validation import integer, real_array

__all__ = ["MovementPrimitive"]


@dataclass(frozen=True)
class MovementPrimitive:
    """A one-dimensional DMP with ``n_basis`` weights (module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> primitive = MovementPrimitive()
    >>> round(float(primitive.returns(np.zeros(10))), 4)  # the spring alone
    0.8832
    """

    n_basis: int = 10
    dt: float = 0.005
    duration: float = 1.0
    goal: float = 1.0
    start: float = 0.0
    alpha_z: float = 25.0
    beta_z: float = 6.25
    alpha_x: float = 8.0
    _response: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        integer(self.n_basis, "n_basis", minimum=2)
        for name in ("dt", "duration", "alpha_z", "beta_z", "alpha_x"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InvalidArgumentError(f"{name} must be a positive number, got {value!r}")
        for name in ("goal", "start"):
            if not np.isfinite(getattr(self, name)):
                raise InvalidArgumentError(f"{name} must be finite, got {getattr(self, name)!r}")
        if self.steps < 1:
            raise InvalidArgumentError(
                f"duration / dt must be at least one step, got {self.duration!r} / {self.dt!r}"
            )
        free = self.integrate(np.zeros(self.n_basis))
        columns = [self.integrate(e) - free for e in np.eye(self.n_basis)]
        object.__setattr__(self, "_response", (free, np.stack(columns, axis=1)))

    @property
    def steps(self):
        """The number of Euler steps, ``round(duration / dt)``."""
        return int(round(self.duration / self.dt))

    def _basis(self):
        centres = np.exp(-self.alpha_x * np.linspace(0.0, 1.0, self.n_basis))
        widths = 1.0 / np.diff(centres) ** 2
        return centres, np.append(widths, widths[-1])

    def integrate(self, weights):
        """The trajectory :math:`y_1, \\dots, y_T` of one weight vector, by direct Euler
        integration (slow; :meth:`trajectories` is the same map, vectorised)."""
        w = self._weights(weights, batch=False)
        centres, widths = self._basis()
        y, z, x = float(self.start), 0.0, 1.0
        out = np.empty(self.steps)
        scale = self.goal - self.start
        for t in range(self.steps):
            psi = np.exp(-widths * (x - centres) ** 2)
            force = psi @ w / psi.sum() * x * scale
            dz = self.alpha_z * (self.beta_z * (self.goal - y) - z) + force
            y, z, x = y + z * self.dt, z + dz * self.dt, x - self.alpha_x * x * self.dt
            out[t] = y
        return out

    def trajectories(self, weights):
        """:math:`a + \\Phi w` for weights of shape ``(n_basis,)`` or ``(k, n_basis)``."""
        W = self._weights(weights, batch=True)
        free, Phi = self._response
        return free + W @ Phi.T

    def returns(self, weights):
        """:math:`R(w) = \\operatorname{mean}_t\\exp(-|g - y_t|)`, one per weight vector."""
        return np.exp(-np.abs(self.goal - self.trajectories(weights))).mean(axis=-1)

    def _weights(self, weights, *, batch):
        w = real_array(weights, "weights")
        if w.shape[-1:] != (self.n_basis,) or w.ndim > (2 if batch else 1):
            raise InvalidArgumentError(
                f"weights must have shape ({self.n_basis},)"
                + (f" or (k, {self.n_basis})" if batch else "")
                + f", got {w.shape}"
            )
        if not np.isfinite(w).all():
            raise InvalidArgumentError("weights must be finite")
        return w
