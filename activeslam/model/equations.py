"""The SLAM model's equations, written once for every backend (paper, section V).

Each function maps *components* (one array per scalar quantity: all robots of a batch, shape
``(K, R)`` in the numeric filters, or one CasADi ``SX`` scalar in the symbolic rollout) to
components, through an ops namespace ``xp`` that provides what the formula calls beyond ``+ - *
/``: ``sin``, ``cos`` and, for the smoothed sensing and segment weights, ``tanh``, ``exp``,
``log1p``, ``abs``, ``maximum``, ``clip``. That namespace is

* ``numpy`` for the reference (:class:`activeslam.model.system.System`, which the estimators and
  the rollout call),
* torch's array-API namespace (``array_api_compat``) for ``backend=torch``, through the same
  :class:`~activeslam.model.system.System` methods,
* CasADi's (:func:`activeslam.core.ops.casadi_ops`, used as
  :data:`activeslam.planning.symbolic.CASADI_OPS`) for the CasADi belief rollout of the gradient
  planners,
* ``numpy`` again inside the compiled kernel (:mod:`activeslam.rollout.kernel`), which compiles
  these very functions with numba and inlines them into its loops, on scalars.

So a change of the model is made here, once, and every rollout follows (the gradient planners'
smoothed rollout composes these into its step once too, :mod:`activeslam.rollout.smoothed`, for
both its CasADi graph and its torch batch). For numba's sake the functions that the kernel
calls stay plain arithmetic on numbers and tuples: no lists or generators, and no calls but to
``xp`` and to each other.

Robot pose ``(x, y, phi)``, commanded speed ``V`` and rotational speed ``omega``; wheel base
``alpha``; step ``dt``. Per-second process noise (Euler-Maruyama, see
:mod:`activeslam.model.system`): the wheel-travel increments ``dW = (dW1, dW2)`` enter through
``g0``.
"""

from __future__ import annotations

from activeslam.core.arrays import Array, Namespace

#: three components of a pose, or a row of a small matrix, as arrays of one batch shape
Triple = tuple[Array, Array, Array]


# ------------------------------------------------------------------------------------- motion
def motion(
    xp: Namespace, x: Array, y: Array, phi: Array, speed: Array, omega: Array, dt: float
) -> Triple:
    """Noise-free pose step, eqs. (13)-(16) integrated over ``dt`` (Euler)::

    x' = x + V cos(phi) dt,   y' = y + V sin(phi) dt,   phi' = phi + omega dt
    """
    return x + speed * xp.cos(phi) * dt, y + speed * xp.sin(phi) * dt, phi + omega * dt


def motion_end(
    xp: Namespace, x: Array, y: Array, phi: Array, speed: Array, omega: Array, dt: float
) -> Triple:
    """The end pose of :func:`motion` iterated over a whole control sequence, without a Python
    loop over the steps: ``speed, omega (..., N)`` along the last axis, the start pose
    ``x, y, phi (...)``. The Euler recursion is a running sum, so it is computed as one:
    ``cumulative_sum`` adds in order, start value first, exactly as the step-by-step recursion
    does (bitwise the same result; ``tests/test_initial_covariance.py``). For the kinematics-only
    end points the samplers' chart needs
    (:meth:`activeslam.model.scenario.Scenario.final_positions`).
    """

    def run(start: Array, increments: Array) -> Array:
        first = xp.broadcast_to(start, increments.shape[:-1])[..., None]
        return xp.cumulative_sum(xp.concat([first, increments], axis=-1), axis=-1)

    # the increments of each step are those of `motion` from the origin (`0 + a` is `a`)
    zero = 0.0 * speed
    turn = motion(xp, zero, zero, zero, speed, omega, dt)[2]
    headings = run(phi, turn)  # (..., N + 1): phi_0 .. phi_N
    dx, dy, _ = motion(xp, zero, zero, headings[..., :-1], speed, omega, dt)
    return run(x, dx)[..., -1], run(y, dy)[..., -1], headings[..., -1]


def motion_jacobian(xp: Namespace, phi: Array, speed: Array, dt: float) -> tuple[Array, Array]:
    """The two off-identity entries of the robot block of ``Phi = df/dx`` (eq. 17):
    ``(dx'/dphi, dy'/dphi) = (-V sin(phi) dt, V cos(phi) dt)``; the block is the identity
    otherwise, and landmarks are static (identity).
    """
    return -speed * xp.sin(phi) * dt, speed * xp.cos(phi) * dt


def noise_gain(
    xp: Namespace, phi: Array, wheel_base: float
) -> tuple[tuple[Array, Array], tuple[Array, Array], tuple[Array, Array]]:
    """``g0`` of eq. (18) without ``dt`` (it maps wheel *travel* increments, m): the rows
    ``((cos/2, cos/2), (sin/2, sin/2), (1/alpha, -1/alpha))`` as nested tuples of components.
    """
    c, s = 0.5 * xp.cos(phi), 0.5 * xp.sin(phi)
    turn = 1.0 / wheel_base
    return (c, c), (s, s), (turn, -turn)


def _row_dot(row: tuple[Array, Array], a1: Array, a2: Array) -> Array:
    """``row . (a1, a2)`` for a row of ``g0``."""
    return row[0] * a1 + row[1] * a2


def noise_displacement(
    gain: tuple[tuple[Array, Array], ...], dw1: Array, dw2: Array
) -> tuple[Array, Array, Array]:
    """``g0 dW``: the pose change of the wheel-travel increments ``(dW1, dW2)``, m."""
    gx, gy, gphi = gain
    return _row_dot(gx, dw1, dw2), _row_dot(gy, dw1, dw2), _row_dot(gphi, dw1, dw2)


def process_noise(
    gain: tuple[tuple[Array, Array], ...], var1: Array, var2: Array
) -> tuple[tuple[Array, Array, Array], ...]:
    """``Q = g0 diag(var1, var2) g0^T`` (the robot block of eq. 11's ``Q``, ``var = sigma_c^2
    dt``): the 3x3 entries as nested tuples (exactly symmetric: ``Q[i][j]`` is ``Q[j][i]``).
    """
    gx, gy, gphi = gain

    def entry(gi: tuple[Array, Array], gj: tuple[Array, Array]) -> Array:
        return gi[0] * var1 * gj[0] + gi[1] * var2 * gj[1]

    xx, xy, xphi = entry(gx, gx), entry(gx, gy), entry(gx, gphi)
    yy, yphi, phiphi = entry(gy, gy), entry(gy, gphi), entry(gphi, gphi)
    return (xx, xy, xphi), (xy, yy, yphi), (xphi, yphi, phiphi)


# -------------------------------------------------------------------------------- measurement
def relative_position(xp: Namespace, phi: Array, dx: Array, dy: Array) -> tuple[Array, Array]:
    """The sighting ``h = R(phi_r)^T (p_t - p_r)``, eqs. (20), (23)-(26), from the observer's
    heading and the target offset ``(dx, dy) = p_t - p_r``: ``(z0, z1)``.
    """
    c, s = xp.cos(phi), xp.sin(phi)
    return c * dx + s * dy, -s * dx + c * dy


def relative_position_jacobian(
    xp: Namespace, phi: Array, dx: Array, dy: Array
) -> tuple[tuple[Array, ...], tuple[Array, ...]]:
    """``dh/d(x_r, y_r, phi_r, x_t, y_t)``: the two rows of the five nonzero columns of ``H``."""
    c, s = xp.cos(phi), xp.sin(phi)
    z0, z1 = relative_position(xp, phi, dx, dy)
    return (-c, -s, z1, c, s), (s, -c, -z0, -s, c)


def sensing_margin(dx: Array, dy: Array, sensing_range: float) -> Array:
    """``(r^2 - d^2) / (2 r)`` for the target offset ``(dx, dy)`` and range ``r``.

    A target is seen iff the margin is ``>= 0`` (``d <= r``; floating point keeps the sign of
    ``r^2 - d^2`` exactly). Near the boundary it is ``(r - d)(r + d) / (2r) ~ r - d``, a
    distance in metres, and unlike ``r - d`` it is smooth at ``d = 0``: the smoothed weights
    below take ``sharpness * margin``.
    """
    return (sensing_range * sensing_range - dx * dx - dy * dy) / (2.0 * sensing_range)


# --------------------------------------------------------------------- smoothed indicators
def sigmoid(xp: Namespace, z: Array) -> Array:
    """``1 / (1 + exp(-z))`` written as ``(1 + tanh(z / 2)) / 2``: no overflow, and exactly 0
    or 1 in floating point once ``|z| > ~40`` (a large sharpness reproduces the hard model).
    """
    return 0.5 * (1.0 + xp.tanh(0.5 * z))


def softplus(xp: Namespace, z: Array) -> Array:
    """``log(1 + exp(z))`` written overflow-free, ``max(z, 0) + log1p(exp(-|z|))``: the
    integral of :func:`sigmoid` (a smoothed step's mean over an interval).
    """
    return xp.maximum(z, 0.0) + xp.log1p(xp.exp(-xp.abs(z)))


def smoothstep(xp: Namespace, z: Array) -> Array:
    """Compact-support step with the sigmoid's slope at 0 (1/4): ``0`` for ``z <= -3``, ``1``
    for ``z >= 3``, the cubic ``x^2 (3 - 2x)``, ``x = (z + 3) / 6``, in between (C^1).
    """
    x = xp.clip((z + 3.0) / 6.0, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


#: sensing-range weights by name: a sighting's weight is ``weight(xp, sharpness * margin)``
SENSING_WEIGHTS = {"sigmoid": sigmoid, "smoothstep": smoothstep}
