"""Quaternion helpers written once, as array code numpy, torch and JAX all run (array-api-compat).

Quaternions are MuJoCo's **w x y z**, body to world, batched over any leading shape (broadcasting
where the arguments' shapes differ); vectors are (..., 3). Each function takes its array functions
from its arguments' own namespace, so the env (torch), the sim2sim evaluator and the motion tools
(numpy) and the brax adapter (JAX) compute the same operations in the same order. Nothing writes
into an array in place, so JAX's immutable arrays run it too.
"""

from __future__ import annotations

from array_api_compat import array_namespace


def quat_conjugate(q):
    """Conjugate (..., 4): the inverse of a unit quaternion."""
    xp = array_namespace(q)
    return xp.concat([q[..., :1], -q[..., 1:]], axis=-1)


def quat_multiply(a, b):
    """Hamilton product a ⊗ b of (..., 4) quaternions (apply b, then a)."""
    xp = array_namespace(a, b)
    aw, ax, ay, az = (a[..., i] for i in range(4))
    bw, bx, by, bz = (b[..., i] for i in range(4))
    return xp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_normalize(q):
    """`q / |q|` over the last axis."""
    xp = array_namespace(q)
    return q / xp.linalg.vector_norm(q, axis=-1, keepdims=True)


def cross(a, b):
    """Cross product of (..., 3) vectors (written out: torch.cross rounds differently)."""
    xp = array_namespace(a, b)
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return xp.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def rotate_inverse(quat, vec):
    """World-frame vectors `vec` (..., 3) in the frame of unit quaternions `quat` (..., 4): R(q)ᵀ v."""
    xp = array_namespace(quat, vec)
    w, u = quat[..., :1], quat[..., 1:]
    return (
        vec * (2.0 * w * w - 1.0)
        - 2.0 * w * cross(u, vec)
        + 2.0 * u * xp.sum(u * vec, axis=-1, keepdims=True)
    )


def rotate(quat, vec):
    """Rotate vectors `vec` (..., 3) by unit quaternions `quat` (..., 4): R(q) v."""
    xp = array_namespace(quat, vec)
    u, v = xp.broadcast_arrays(quat[..., 1:], vec)
    uv = cross(u, v)
    return v + 2.0 * (quat[..., :1] * uv + cross(u, uv))


def gravity_in_body(quat):
    """The unit down vector (0, 0, -1) in the frame of `quat` (..., 4): (..., 3), [0, 0, -1] upright."""
    xp = array_namespace(quat)
    zeros = xp.zeros_like(quat[..., 1:3])
    down = xp.concat([zeros, -xp.ones_like(quat[..., :1])], axis=-1)
    return rotate_inverse(quat, down)


def quat_to_matrix(q):
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    xp = array_namespace(q)
    w, x, y, z = (q[..., i] for i in range(4))
    rows = [
        xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        xp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        xp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ]
    return xp.stack(rows, axis=-2)


def rotation_matrix_first_two_columns(q):
    """(..., 6): the first two columns of the rotation matrix of `q`, row by row
    [R00, R01, R10, R11, R20, R21]: a continuous orientation code (identity: 1, 0, 0, 1, 0, 0)."""
    xp = array_namespace(q)
    w, x, y, z = (q[..., i] for i in range(4))
    return xp.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
        ],
        axis=-1,
    )


def yaw_angle(q):
    """Heading (...,) of unit quaternions (..., 4): the rotation about world z of the body's x axis."""
    xp = array_namespace(q)
    w, x, y, z = (q[..., i] for i in range(4))
    return xp.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quat(yaw):
    """Quaternions (..., 4) of rotations by `yaw` (...,) about the world z axis."""
    xp = array_namespace(yaw)
    zeros = xp.zeros_like(yaw)
    return xp.stack([xp.cos(yaw / 2), zeros, zeros, xp.sin(yaw / 2)], axis=-1)


def yaw_only(q):
    """The heading part (..., 4) of unit quaternions (..., 4): a rotation about world z by the yaw of
    the body's x axis (Isaac Lab's `yaw_quat`)."""
    return yaw_quat(yaw_angle(q))


def quat_error_angle(q_ref, q):
    """Angle (...,) in [0, π] of the rotation between unit quaternions: 2·acos(|w|) of q_ref⁻¹ ⊗ q,
    computed as 2·atan2(|xyz|, |w|) (no loss of precision near 0)."""
    xp = array_namespace(q_ref, q)
    d = quat_multiply(quat_conjugate(q_ref), q)
    return 2.0 * xp.atan2(xp.linalg.vector_norm(d[..., 1:], axis=-1), xp.abs(d[..., 0]))


def quat_to_axis_angle(q):
    """Quaternion log (..., 3): rotation axis times angle in [0, π], the shorter way round (q and -q
    are one rotation)."""
    xp = array_namespace(q)
    q = xp.where(q[..., :1] < 0, -q, q)
    sin_half = xp.linalg.vector_norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * xp.atan2(sin_half, q[..., :1])
    # angle / sin(angle / 2) -> 2 / w for small angles; avoid 0 / 0.
    small = sin_half < 1e-9
    scale = xp.where(small, 2.0 / q[..., :1], angle / xp.where(small, xp.ones_like(sin_half), sin_half))
    return q[..., 1:] * scale


def slerp(q0, q1, alpha):
    """Spherical linear interpolation on the shortest path; `alpha` (...,) in [0, 1] broadcast over
    the leading axes; `alpha = 0` returns `q0` itself (to rounding)."""
    xp = array_namespace(q0, q1)
    alpha = xp.asarray(alpha, dtype=xp.float64)[..., None]
    dot = xp.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = xp.where(dot < 0.0, -q1, q1)
    dot = xp.abs(dot)
    theta = xp.acos(xp.clip(dot, -1.0, 1.0))
    sin_theta = xp.sin(theta)
    near = sin_theta < 1e-6  # nearly equal: the linear blend is exact to rounding
    safe = xp.where(near, xp.ones_like(sin_theta), sin_theta)
    w0 = xp.where(near, 1.0 - alpha, xp.sin((1.0 - alpha) * theta) / safe)
    w1 = xp.where(near, alpha, xp.sin(alpha * theta) / safe)
    return quat_normalize(w0 * q0 + w1 * q1)
