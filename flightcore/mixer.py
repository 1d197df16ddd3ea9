"""X-frame mixer: rotor speeds <-> thrust and body torques (U1..U4).

Forward map (docs/thesis.md slip 1: eqs 3.27-3.29 and 3.52-3.55 are the mixer; eq. 3.21 is a slip)::

    U1 = k_T (w1^2 + w2^2 + w3^2 + w4^2)                      # eq. 3.5
    U2 = (l k_T / sqrt 2) (w1^2 + w2^2 - w3^2 - w4^2)        # eq. 3.27, roll torque (body x)
    U3 = (l k_T / sqrt 2) (w1^2 - w2^2 - w3^2 + w4^2)        # eq. 3.28, pitch torque (body y)
    U4 = -k_D (w1^2 + w3^2 - w2^2 - w4^2)                    # eq. 3.29, yaw torque (body z)

so, in the FLU body frame, rotor 1 sits rear-left, 2 front-left, 3 front-right, 4 rear-right;
rotors 1 and 3 spin counter-clockwise seen from above (their drag torque is -z), 2 and 4 clockwise.
For U4 > 0, w2 and w4 rise (eqs 3.52-3.55; docs/thesis.md slip 2 — the Section 3.2 text says w1, w3).

Inverse (eqs 3.52-3.55) in squared speeds, s_i = w_i^2::

    s_i = t + a_i r + b_i p + c_i y,   t = U1/(4 k_T),  r = sqrt2 U2/(4 k_T l),
                                       p = sqrt2 U3/(4 k_T l),  y = U4/(4 k_D)
    a = (+, +, -, -),  b = (+, -, -, +),  c = (-, +, -, +)

Desaturation (`Mixer.inverse`), in squared-speed space with limits [w_min^2, w_max^2]. The priority
is roll/pitch torque, then thrust, then yaw torque — the order of PX4's sequential-desaturation
allocator (ControlAllocationSequentialDesaturation.cpp), whose yaw is mixed last:

A demand whose squared speeds all lie inside the limits is passed through unchanged. Otherwise:

1. Roll/pitch: rotors 1 and 3 differ by 2(r + p) and rotors 2 and 4 by 2(r - p) whatever the
   thrust and yaw, so roll/pitch fit iff |r| + |p| <= (s_max - s_min)/2. If not, both are
   scaled by the same factor: the direction of the roll/pitch torque (the tilt axis) is kept,
   and as much of its size as fits.
2. Thrust: the collective t is moved to the nearest value for which every rotor fits with
   some yaw term between 0 and the demanded one (yaw may shrink, never flip sign). With
   ``allow_thrust_increase=True`` (default; PX4 ``MC_AIRMODE=1``, roll/pitch airmode) t may
   rise at low throttle to keep roll/pitch authority; with False (PX4's default
   ``MC_AIRMODE=0``) it may only be lowered, and at low throttle the rotors are clipped at
   w_min (roll/pitch torque is then lost, not thrust added).
   With ``yaw_reserve_frac`` = f > 0 the thrust step must instead keep a yaw term of at least
   min(|y|, f * span/2) (span/2 = the largest yaw term a hovering X quad can make), so the
   collective is lowered to make room for that much yaw: a yaw reserve, the yaw-first part of
   PX4's ``MC_AIRMODE=2`` (yaw airmode) limited to a share of the range. Roll/pitch still come
   first: if they leave no room for the reserve, it is dropped (f = 0 behaviour). f = 0 is the
   strict roll/pitch > thrust > yaw order of PX4's default.
3. Yaw: y is clipped to the interval that fits at that thrust (roll, pitch and thrust are not
   touched to make room for yaw beyond the reserve).
4. Every squared speed is finally clipped to [s_min, s_max] (a no-op after 1-3 except for
   ``allow_thrust_increase=False`` at low throttle) and the square root taken.

Never NaN: a NaN input component is replaced by 0, +-inf by +-1e9 (full saturation that way);
``last_invalid`` then reads True. ``last_saturated`` says whether the achieved U differs from the
demand; ``last_achieved_u`` is the U1..U4 the clipped speeds deliver (for anti-windup).
The maths is the `mixer_inverse` / `mixer_forward` kernels (flightcore.jit: compiled when numba
is there, the same Python otherwise), called by `Mixer` and by the compiled flight.
"""

from __future__ import annotations

import math

from flightcore.jit import kernel
from flightcore.params import VehicleParams
from flightcore.types import Vec4

_SQRT2 = math.sqrt(2.0)
_HUGE = 1e9  # stand-in for +-inf inputs: far beyond any feasible thrust or torque


def max_torques_nm(params: VehicleParams) -> tuple[float, float]:
    """Largest roll/pitch and yaw torques the rotors can make at all (eqs 3.27-3.29): half the
    rotors at omega_max, the other half at omega_min. Controllers clamp to these; the mixer's
    desaturation handles the combinations."""
    ds = params.omega_max_rad_s**2 - params.omega_min_rad_s**2
    roll_pitch = 2.0 * params.arm_length_m * params.k_thrust_n_s2 / math.sqrt(2.0) * ds
    yaw = 2.0 * params.k_drag_nm_s2 * ds
    return roll_pitch, yaw


@kernel
def _sanitise(x: float) -> tuple[float, bool]:
    """(value, was_valid): NaN -> 0 (invalid), +-inf -> +-_HUGE (invalid), finite values
    clamped to +-_HUGE (valid: they saturate anyway)."""
    if x != x:
        return 0.0, False
    valid = x != math.inf and x != -math.inf
    return (_HUGE if x > _HUGE else (-_HUGE if x < -_HUGE else x)), valid


@kernel
def mixer_forward(kt: float, c_rp: float, kd: float, w1: float, w2: float, w3: float, w4: float) -> Vec4:
    """(U1 N, U2 N m, U3 N m, U4 N m) from rotor speeds (rad/s); eqs 3.5, 3.27-3.29.
    c_rp = l k_T / sqrt 2."""
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    return (
        kt * (s1 + s2 + s3 + s4),
        c_rp * (s1 + s2 - s3 - s4),
        c_rp * (s1 - s2 - s3 + s4),
        -kd * (s1 + s3 - s2 - s4),
    )


@kernel
def _thrust_interval(
    s_min: float,
    s_max: float,
    ep_min: float,
    ep_max: float,
    em_min: float,
    em_max: float,
    y_lo: float,
    y_hi: float,
) -> tuple[float, float]:
    """[t_lo, t_hi]: the collectives for which some yaw in [y_lo, y_hi] keeps every rotor in
    [s_min, s_max] (rotors 2, 4 get t + e + y, rotors 1, 3 get t + e - y)."""
    return (
        max(s_min - ep_min - y_hi, s_min - em_min + y_lo, s_min - 0.5 * (ep_min + em_min)),
        min(s_max - em_max + y_hi, s_max - ep_max - y_lo, s_max - 0.5 * (em_max + ep_max)),
    )


@kernel
def _desaturate(
    t: float,
    r: float,
    p: float,
    y: float,
    s_min: float,
    s_max: float,
    allow_thrust_increase: bool,
    yaw_reserve_frac: float,
) -> Vec4:
    """Squared speeds for an infeasible demand, by priority roll/pitch > thrust > yaw."""
    span = s_max - s_min
    # 1. roll/pitch: rotors 1, 3 (and 2, 4) differ by 2(r + p) (2(r - p)) whatever t and y
    #    are, so |r| + |p| <= span/2 is necessary and sufficient: scale both if it fails.
    half = abs(r) + abs(p)
    if 2.0 * half > span:
        k = span / (2.0 * half)
        r *= k
        p *= k
    e1, e2, e3, e4 = r + p, r - p, -r - p, -r + p
    ep_max, ep_min = (e2, e4) if e2 >= e4 else (e4, e2)  # rotors 2, 4 take +y
    em_max, em_min = (e1, e3) if e1 >= e3 else (e3, e1)  # rotors 1, 3 take -y
    y_lo, y_hi = (y, 0.0) if y < 0.0 else (0.0, y)  # yaw may shrink towards 0, not flip
    # 2. thrust: the nearest t for which some yaw in [y_lo, y_hi] keeps all rotors inside
    #    (the projection of the feasible (t, y) polygon on t; it contains y = 0 solutions).
    #    With a yaw reserve, the yaw kept while choosing t is at least min(|y|, reserve).
    t_lo, t_hi = _thrust_interval(s_min, s_max, ep_min, ep_max, em_min, em_max, y_lo, y_hi)
    reserve = yaw_reserve_frac * 0.5 * span
    if reserve > 0.0 and y != 0.0:
        keep = min(abs(y), reserve)
        k_lo, k_hi = (y_lo, -keep) if y < 0.0 else (keep, y_hi)
        r_lo, r_hi = _thrust_interval(s_min, s_max, ep_min, ep_max, em_min, em_max, k_lo, k_hi)
        if r_lo <= r_hi:  # roll/pitch leave room for the reserve: choose t with it
            t_lo, t_hi = r_lo, r_hi
    if t > t_hi:
        t = t_hi
    elif t < t_lo and allow_thrust_increase:
        t = t_lo
    # 3. yaw: clip to what fits at this thrust (and between 0 and the demand).
    lo = max(s_min - t - ep_min, t + em_max - s_max, y_lo)
    hi = min(s_max - t - ep_max, t + em_min - s_min, y_hi)
    if lo > hi:  # empty only by rounding (or at idle with allow_thrust_increase=False)
        lo = hi = min(max(0.5 * (lo + hi), y_lo), y_hi)
    y = lo if y < lo else (hi if y > hi else y)
    # 4. final clip: rounding, and allow_thrust_increase=False at low throttle.
    s1, s2, s3, s4 = t + e1 - y, t + e2 + y, t + e3 - y, t + e4 + y
    return (
        s_min if s1 < s_min else (s_max if s1 > s_max else s1),
        s_min if s2 < s_min else (s_max if s2 > s_max else s2),
        s_min if s3 < s_min else (s_max if s3 > s_max else s3),
        s_min if s4 < s_min else (s_max if s4 > s_max else s4),
    )


@kernel
def mixer_inverse(
    u1_n: float,
    u2_nm: float,
    u3_nm: float,
    u4_nm: float,
    inv_t: float,
    inv_rp: float,
    inv_y: float,
    s_min: float,
    s_max: float,
    w_min: float,
    w_max: float,
    kt: float,
    c_rp: float,
    kd: float,
    allow_thrust_increase: bool,
    yaw_reserve_frac: float,
) -> tuple[float, float, float, float, bool, bool, float, float, float, float]:
    """(w1..w4 rad/s in [w_min, w_max], saturated, invalid, achieved U1..U4) for the demand,
    desaturated (module docstring). The one implementation: `Mixer.inverse` and the compiled
    flight call it."""
    valid = True
    # One chained comparison per input on the fast path: False for NaN, +-inf and values
    # beyond +-_HUGE (which would overflow the squared-speed arithmetic).
    if not (
        -_HUGE <= u1_n <= _HUGE
        and -_HUGE <= u2_nm <= _HUGE
        and -_HUGE <= u3_nm <= _HUGE
        and -_HUGE <= u4_nm <= _HUGE
    ):
        u1_n, v1 = _sanitise(u1_n)
        u2_nm, v2 = _sanitise(u2_nm)
        u3_nm, v3 = _sanitise(u3_nm)
        u4_nm, v4 = _sanitise(u4_nm)
        valid = v1 and v2 and v3 and v4
    t = u1_n * inv_t
    r = u2_nm * inv_rp
    p = u3_nm * inv_rp
    y = u4_nm * inv_y
    # A demand that fits is passed through untouched (eqs 3.52-3.55).
    s1 = t + r + p - y
    s2 = t + r - p + y
    s3 = t - r - p - y
    s4 = t - r + p + y
    if s_min <= s1 <= s_max and s_min <= s2 <= s_max and s_min <= s3 <= s_max and s_min <= s4 <= s_max:
        saturated = False
    else:
        saturated = True
        s1, s2, s3, s4 = _desaturate(t, r, p, y, s_min, s_max, allow_thrust_increase, yaw_reserve_frac)
    w1, w2, w3, w4 = math.sqrt(s1), math.sqrt(s2), math.sqrt(s3), math.sqrt(s4)
    # sqrt rounding may step a ulp outside the limits: keep the promise exactly.
    if (
        w1 < w_min
        or w2 < w_min
        or w3 < w_min
        or w4 < w_min
        or w1 > w_max
        or w2 > w_max
        or w3 > w_max
        or w4 > w_max
    ):
        w1 = min(max(w1, w_min), w_max)
        w2 = min(max(w2, w_min), w_max)
        w3 = min(max(w3, w_min), w_max)
        w4 = min(max(w4, w_min), w_max)
    # what the squared speeds deliver (eqs 3.5, 3.27-3.29 on s_i = w_i^2), for anti-windup
    return (
        w1,
        w2,
        w3,
        w4,
        saturated,
        not valid,
        kt * (s1 + s2 + s3 + s4),
        c_rp * (s1 + s2 - s3 - s4),
        c_rp * (s1 - s2 - s3 + s4),
        -kd * (s1 + s3 - s2 - s4),
    )


class Mixer:
    """Forward and inverse X-frame mixer for one vehicle's nominal parameters."""

    __slots__ = (
        "_c_rp",
        "_inv_rp",
        "_inv_t",
        "_inv_y",
        "_kd",
        "_kt",
        "_s_max",
        "_s_min",
        "_w_max",
        "_w_min",
        "allow_thrust_increase",
        "last_achieved_u",
        "last_invalid",
        "last_saturated",
        "params",
        "yaw_reserve_frac",
    )

    def __init__(
        self, params: VehicleParams, allow_thrust_increase: bool = True, yaw_reserve_frac: float = 0.0
    ) -> None:
        if not (
            isinstance(yaw_reserve_frac, (int, float))
            and not isinstance(yaw_reserve_frac, bool)
            and 0.0 <= yaw_reserve_frac <= 1.0
        ):
            raise ValueError(f"yaw_reserve_frac: must be a number in [0, 1], got {yaw_reserve_frac!r}")
        self.params = params
        self.allow_thrust_increase = allow_thrust_increase
        self.yaw_reserve_frac = float(yaw_reserve_frac)
        kt, kd, arm_m = params.k_thrust_n_s2, params.k_drag_nm_s2, params.arm_length_m
        self._kt = kt
        self._kd = kd
        self._c_rp = arm_m * kt / _SQRT2  # eqs 3.27-3.28 factor l k_T / sqrt 2
        self._inv_t = 1.0 / (4.0 * kt)  # eqs 3.52-3.55: U1/(4 k_T)
        self._inv_rp = _SQRT2 / (4.0 * kt * arm_m)  # sqrt 2 U2/(4 k_T l)
        self._inv_y = 1.0 / (4.0 * kd)  # U4/(4 k_tau)
        self._w_min = params.omega_min_rad_s
        self._w_max = params.omega_max_rad_s
        self._s_min = self._w_min**2
        self._s_max = self._w_max**2
        self.last_saturated = False
        self.last_invalid = False
        self.last_achieved_u: Vec4 = (0.0, 0.0, 0.0, 0.0)

    # -- forward ---------------------------------------------------------------------------
    def forward(self, omega_rad_s: Vec4) -> Vec4:
        """(U1 N, U2 N m, U3 N m, U4 N m) from rotor speeds (rad/s); eqs 3.5, 3.27-3.29."""
        w1, w2, w3, w4 = omega_rad_s
        return mixer_forward(self._kt, self._c_rp, self._kd, w1, w2, w3, w4)

    # -- inverse ---------------------------------------------------------------------------
    def inverse_unclipped(self, u: Vec4) -> Vec4:
        """Squared rotor speeds (rad^2/s^2) of eqs 3.52-3.55, no limits; may be negative."""
        u1, u2, u3, u4 = u
        t = u1 * self._inv_t
        r = u2 * self._inv_rp
        p = u3 * self._inv_rp
        y = u4 * self._inv_y
        return (t + r + p - y, t + r - p + y, t - r - p - y, t - r + p + y)

    def inverse(self, u1_n: float, u2_nm: float, u3_nm: float, u4_nm: float) -> Vec4:
        """Rotor speeds (rad/s) in [w_min, w_max] for the demand, desaturated (module docstring)."""
        w1, w2, w3, w4, saturated, invalid, a1, a2, a3, a4 = mixer_inverse(
            u1_n,
            u2_nm,
            u3_nm,
            u4_nm,
            self._inv_t,
            self._inv_rp,
            self._inv_y,
            self._s_min,
            self._s_max,
            self._w_min,
            self._w_max,
            self._kt,
            self._c_rp,
            self._kd,
            self.allow_thrust_increase,
            self.yaw_reserve_frac,
        )
        self.last_invalid = invalid
        self.last_saturated = saturated
        self.last_achieved_u = (a1, a2, a3, a4)
        return (w1, w2, w3, w4)

    def _desaturate(self, t: float, r: float, p: float, y: float) -> Vec4:
        """Squared speeds for an infeasible demand, by priority roll/pitch > thrust > yaw."""
        return _desaturate(
            t, r, p, y, self._s_min, self._s_max, self.allow_thrust_increase, self.yaw_reserve_frac
        )
