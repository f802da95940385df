"""Built-in styled walks: a procedural gait generator on the canonical 20-joint skeleton.

The viewer must work on a fresh machine with no data of the user's, and the method needs pairs of
walks whose style difference is *known*, so that tests can check what it recovers. This module
makes such walks from joint-angle curves; it uses no third-party motion data.

How a clip is made (:func:`generate`)
-------------------------------------
1. **Timing.** A gait cycle runs from left heel strike to the next one. Four events per cycle
   (left heel strike at 0, right toe off at ``d``, right heel strike at ``h``, left toe off at
   ``h + d``) are set by the style: ``d`` is the double-support share, ``h = 0.5`` for a symmetric
   walk and smaller for a limp (a short left single support). Each leg's own phase ``p`` is a
   piecewise-linear warp of the cycle so that heel strike is ``p = 0`` and toe off ``p = 0.6``;
   the joint-angle curves are written on ``p``. The cycle rate (cadence) varies smoothly from
   cycle to cycle with the clip's noise.
2. **Joint angles.** Hip and knee flexion are periodic cubic splines through key values (a
   Winter-like normal gait, reshaped by the style), hip ab/adduction shifts the body over the
   stance foot, the pelvis rotates with the leg difference and drops on the swing side, the trunk
   leans and counter-rotates, the head pitches, the arms swing opposite to the legs with the elbow
   following. The ankle is driven through the foot's *world* pitch: a roll-over profile in stance
   (heel rocker, flat foot, toe rocker) and a swing curve from toe-off pitch back to heel-strike
   pitch (plus a style's extra dorsiflexion); the ankle angle is whatever puts the foot there, so
   the sole stays on the ground in stance and the toes rise after toe off whatever hip and knee do.
3. **Root travel from the stance foot.** With the root held at the origin, each frame's pivot of
   the stance foot (heel before heel-off, ball after) is found; the root moves by minus that
   pivot's displacement, and its height puts the pivot on the ground. In double support the two
   feet share the anchor with weights that pass smoothly from the trailing to the leading foot.
   So forward speed and vertical bob *emerge* from the angles rather than being imposed.
4. **Foot locking.** The angle curves do not form a closed chain in double support, so each
   stance gets a footprint (from its first frame) and the leg is corrected by analytic two-bone IK
   (knee flexion from the law of cosines, then the smallest hip rotation that points the leg at the
   target) so that the foot rolls over its footprint exactly; the correction fades out after toe
   off, while the foot is in the air, and the last tenth of each swing is a cubic that lands the
   ankle on its footprint at rest. In late stance, where the body has moved on and the leg would
   have to straighten to keep the ball planted (and then snap back to the curve's bent knee at toe
   off), the heel rises instead: the foot pitches toes-down just enough for the knee to keep its
   curve (:func:`_heel_rise`), and the swing starts from that pitch. Where a target would need a
   straight knee (a leading leg reaching for the ground) the root is first lowered smoothly
   around heel strike, as a walker sinks into double support. A swing foot that would come closer
   to the ground than ``toe_clearance`` (a sine bump over the swing) has its ankle lifted by the
   same IK. The walk is generated one cycle longer at each end and cut, so no stance or swing in
   the clip meets an edge.

Measured (8 s clips, seeds 0-5, 30 fps): the planted toe moves at most 0.003 mm per frame, no joint
goes below the ground, generation takes 20-70 ms per clip (and at every corner of the option
ranges, 20-240 fps included, a planted toe moves under 0.2 mm per frame and nothing goes 2 mm below
the ground: tests/core/test_gait.py); the neutral walk goes 1.16 m/s at 105
steps/min with a 5.2 cm vertical bob and 64 degrees of peak knee flexion (the Bandai-Namco normal
walk: 1.25 m/s, 72 degrees); the speed ranking angry > happy > neutral > sad ~ old matches the
Bandai-Namco styles'. Peak joint accelerations (99.9th percentile, m/s^2): 25-60 for neutral,
limp-left, old, sad and angry, about 100 for happy (its deep loading knee and steep push-off),
against 29-79 in the Bandai-Namco captures.

Design choices
--------------
- Joints are named exactly as the canonical slots with ``CANONICAL_PARENTS``, every joint's rest
  frame is the world frame (the figure faces +Z, +X is its left, Y up, metres), and the arms hang
  down in the rest pose so that flexion angles read directly as rotations about X. End Sites have
  zero offsets, so the :class:`~motionviewer.core.motion.Motion` holds exactly the 20 canonical
  joints and maps onto itself.
- Rotations are built as matrices and written as ``Zrotation Xrotation Yrotation`` channels (the
  most common BVH order); all angles stay well inside +-90 degrees about X, away from that order's
  gimbal lock.
- The generator is deterministic for a given (style, seed, options): the random stream is seeded
  by the seed *and* the style name, so two styles with the same seed do not share their noise.
"""

from __future__ import annotations

import logging
import math
import zlib
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d, maximum_filter1d
from scipy.spatial.transform import Rotation

from motionviewer.core.errors import ParameterError, check_range
from motionviewer.core.io.bvh import BvhData
from motionviewer.core.skeleton import CANONICAL_JOINTS, CANONICAL_PARENTS

__all__ = [
    "GaitStyle", "STYLES", "REST_OFFSETS", "OPTION_RANGES", "generate",
]

log = logging.getLogger(__name__)

#: rest offsets of the canonical joints (metres, parent frame = world frame in the rest pose):
#: a 1.75 m adult standing with the arms hanging; hips 0.98 m above the ground, head joint 1.61 m
#: (the top of the head about 12 cm higher)
REST_OFFSETS = {
    "hips": (0.0, 0.0, 0.0),
    "spine": (0.0, 0.22, -0.01),
    "neck": (0.0, 0.26, -0.01),
    "head": (0.0, 0.14, 0.03),
    "l_shoulder": (0.17, -0.03, -0.01), "l_elbow": (0.0, -0.29, 0.0),
    "l_wrist": (0.0, -0.25, 0.0), "l_hand": (0.0, -0.08, 0.0),
    "r_shoulder": (-0.17, -0.03, -0.01), "r_elbow": (0.0, -0.29, 0.0),
    "r_wrist": (0.0, -0.25, 0.0), "r_hand": (0.0, -0.08, 0.0),
    "l_hip": (0.09, -0.06, 0.0), "l_knee": (0.0, -0.43, 0.0),
    "l_ankle": (0.0, -0.42, 0.0), "l_toe": (0.0, -0.07, 0.13),
    "r_hip": (-0.09, -0.06, 0.0), "r_knee": (0.0, -0.43, 0.0),
    "r_ankle": (0.0, -0.42, 0.0), "r_toe": (0.0, -0.07, 0.13),
}
_OFFSETS = np.array([REST_OFFSETS[n] for n in CANONICAL_JOINTS], dtype=float)
_J = {n: i for i, n in enumerate(CANONICAL_JOINTS)}
#: contact points of the foot in the ankle's frame: the heel and the ball (= the toe joint)
_HEEL = np.array([0.0, -0.07, -0.05])
_BALL = np.array(REST_OFFSETS["l_toe"])
_TOE_OFF_P = 0.6  # leg phase of toe off: the curves are written with stance on [0, 0.6)
_TOE_OUT = 6.0  # degrees each foot points outward
_EPS = 1e-9

# Neutral joint-angle key values on the leg phase p (0 = heel strike, 0.6 = toe off), degrees,
# after Winter's normal-gait averages; positive = flexion (thigh forward, shank back).
_HIP_KEYS = ((0.0, 23.0), (0.12, 20.0), (0.3, 6.0), (0.5, -10.0), (0.6, -5.0), (0.75, 15.0), (0.87, 25.0))


@dataclass(frozen=True)
class GaitStyle:
    """A walking style as a set of gait parameters (angles in degrees, cadence in steps/min).

    Attributes
    ----------
    name, description : str
    cadence : float
        Steps per minute (two steps per gait cycle).
    double_support : float
        Share of the cycle in each double-support phase.
    left_single_support : float
        Share of the cycle the left foot carries the body alone; ``0.5 - double_support`` is
        symmetric, less is an antalgic (painful-left) gait.
    hip_range, hip_offset : float
        Scale of the hip flexion swing around its mean, and a constant added flexion.
    knee_rest, knee_load, knee_swing : float
        Knee flexion at heel strike, its extra flexion in loading response, and its swing peak.
    left_knee_rest, left_knee_load, left_knee_swing : float or None
        Left-knee overrides (the guarded knee of ``limp-left``).
    left_hip_range, right_hip_range : float
        Extra scale of each hip's swing (a limp shortens the sound leg's step).
    heel_pitch, toe_pitch, heel_off : float
        Foot pitch at heel strike (toes up), at toe off (toes down), and leg phase of heel-off.
    ankle_swing : float
        Added dorsiflexion in swing (foot clearance).
    hip_abduction : float
        Peak hip adduction in stance (shifts the body over the stance foot).
    swing_abduction : tuple of float
        Hip abduction in swing (circumduction), per leg ``(left, right)``.
    left_hip_hike : float
        Pelvis raised on the left during left swing (clears a stiff leg's foot).
    toe_clearance : float
        Metres: the lowest point of a swing foot is kept at least this far above the ground in
        mid swing (a sine bump over the swing); where the angles would bring it lower, the ankle is
        lifted by IK.
    pelvis_yaw, pelvis_roll, pelvis_tilt : float
        Pelvis rotation amplitude, obliquity amplitude, anterior tilt.
    trunk_lean, trunk_lateral, head_pitch : float
        Forward lean of the trunk, lean toward the left in left stance, head pitch (down +).
    arm_swing, arm_abduction, elbow_flex, elbow_swing : float
        Shoulder flexion amplitude, abduction, elbow flexion and its gain with the arm swing.
    noise : float
        Default per-clip variation (degrees of smooth joint-angle noise; also scales the
        cycle-to-cycle variation of cadence and amplitude).
    """

    name: str
    description: str
    cadence: float = 110.0
    double_support: float = 0.1
    left_single_support: float = 0.4
    hip_range: float = 1.0
    hip_offset: float = 0.0
    knee_rest: float = 3.0
    knee_load: float = 13.0
    knee_swing: float = 64.0
    left_knee_rest: float | None = None
    left_knee_load: float | None = None
    left_knee_swing: float | None = None
    left_hip_range: float = 1.0
    right_hip_range: float = 1.0
    heel_pitch: float = 14.0
    toe_pitch: float = 30.0
    heel_off: float = 0.4
    ankle_swing: float = 0.0
    hip_abduction: float = 3.0
    swing_abduction: tuple = (0.0, 0.0)
    left_hip_hike: float = 0.0
    toe_clearance: float = 0.025
    pelvis_yaw: float = 5.0
    pelvis_roll: float = 4.0
    pelvis_tilt: float = 3.0
    trunk_lean: float = 3.0
    trunk_lateral: float = 0.0
    head_pitch: float = 0.0
    arm_swing: float = 18.0
    arm_abduction: float = 6.0
    elbow_flex: float = 15.0
    elbow_swing: float = 0.5
    noise: float = 1.0


STYLES = {s.name: s for s in (
    GaitStyle("neutral", "an ordinary walk at a comfortable pace"),
    GaitStyle(
        "limp-left", "painful left knee: short, stiff left stance with a guarded, barely bending "
        "left knee; the left leg swings out to clear the foot and the trunk sways sideways over it "
        "(its forward lean stays a normal walk's)",
        cadence=100.0, double_support=0.12, left_single_support=0.3, left_hip_range=0.85, right_hip_range=0.7,
        left_knee_rest=12.0, left_knee_load=2.0, left_knee_swing=28.0, ankle_swing=6.0,
        swing_abduction=(9.0, 0.0), left_hip_hike=6.0, toe_clearance=0.012, trunk_lateral=5.0, pelvis_roll=5.0, arm_swing=14.0, noise=1.0),
    GaitStyle(
        "old", "elderly: stooped trunk, head forward, short slow shuffling steps, flat feet, "
        "little arm swing", cadence=94.0, double_support=0.15, left_single_support=0.35,
        hip_range=0.65, hip_offset=6.0, knee_rest=8.0, knee_load=6.0, knee_swing=48.0,
        heel_pitch=5.0, toe_pitch=15.0, heel_off=0.45, ankle_swing=4.0, pelvis_yaw=2.5,
        pelvis_roll=2.0, pelvis_tilt=6.0, trunk_lean=22.0, head_pitch=8.0, arm_swing=8.0,
        arm_abduction=8.0, elbow_flex=30.0, elbow_swing=0.3, noise=1.2),
    GaitStyle(
        "happy", "happy: bouncy springy steps with strong push-off, wide arm swing, head up",
        cadence=122.0, double_support=0.09, left_single_support=0.41, hip_range=1.1,
        knee_load=40.0, knee_swing=65.0, heel_pitch=16.0, toe_pitch=42.0, heel_off=0.34,
        pelvis_yaw=7.0, pelvis_roll=5.0, trunk_lean=-2.0, head_pitch=-6.0, arm_swing=34.0,
        arm_abduction=10.0, elbow_flex=20.0, elbow_swing=0.5),
    GaitStyle(
        "sad", "sad: slow dragging steps, slumped trunk, head hanging down, arms barely swinging",
        cadence=88.0, double_support=0.13, left_single_support=0.37, hip_range=0.75,
        knee_rest=5.0, knee_load=8.0, knee_swing=50.0, heel_pitch=8.0, toe_pitch=18.0,
        heel_off=0.45, pelvis_yaw=3.0, pelvis_roll=2.5, trunk_lean=10.0, head_pitch=28.0,
        arm_swing=5.0, arm_abduction=4.0, elbow_flex=8.0, elbow_swing=0.2),
    GaitStyle(
        "angry", "angry: fast heavy stomping steps, stiff knees, leaning forward, stiff arms "
        "with bent elbows pumping", cadence=128.0, double_support=0.08, left_single_support=0.42,
        hip_range=1.15, knee_rest=2.0, knee_load=7.0, knee_swing=55.0, heel_pitch=20.0,
        toe_pitch=30.0, pelvis_yaw=6.0, pelvis_roll=3.0, trunk_lean=9.0, head_pitch=6.0,
        arm_swing=24.0, arm_abduction=12.0, elbow_flex=55.0, elbow_swing=0.1),
)}

#: longest clip generated: working memory is about 15 kB per frame (600 s at 60 fps is 0.5 GB)
MAX_FRAMES = 36_000
#: per-clip options of :func:`generate` and ``demo:`` names: (low, high, integer)
OPTION_RANGES = {
    "seed": (0, 2**31 - 1, True),
    "speed": (0.5, 2.0, False),
    "step_length": (0.5, 1.5, False),
    "noise": (0.0, 5.0, False),
    "duration": (1.0, 600.0, False),
    "fps": (20.0, 240.0, False),
}


# ---------------------------------------------------------------------------------------------
# small vectorised rotation helpers (matrices, shape (..., 3, 3))

def _rx(deg):
    a = np.radians(np.asarray(deg, dtype=float))
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 0, 0] = 1
    m[..., 1, 1], m[..., 1, 2], m[..., 2, 1], m[..., 2, 2] = c, -s, s, c
    return m


def _ry(deg):
    a = np.radians(np.asarray(deg, dtype=float))
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 1, 1] = 1
    m[..., 0, 0], m[..., 0, 2], m[..., 2, 0], m[..., 2, 2] = c, s, -s, c
    return m


def _rz(deg):
    a = np.radians(np.asarray(deg, dtype=float))
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 2, 2] = 1
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1] = c, -s, s, c
    return m


def _mm(*ms):
    out = ms[0]
    for m in ms[1:]:
        out = out @ m
    return out


def _tr(m):
    return np.swapaxes(m, -1, -2)


def _apply(m, v):
    """``m @ v`` for stacks of matrices (F, 3, 3) and vectors (F, 3) or (3,)."""
    return np.einsum("...ij,...j->...i", m, v)


def _slerp(r0, r1, w):
    """Per-frame rotation from ``r0`` (w = 0) to ``r1`` (w = 1), matrices (F, 3, 3)."""
    delta = Rotation.from_matrix(_tr(r0) @ r1).as_rotvec()
    return r0 @ Rotation.from_rotvec(delta * np.asarray(w)[:, None]).as_matrix()


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


# ---------------------------------------------------------------------------------------------
# timing

def _leg_phases(tau, style):
    """Leg phases (0 = heel strike, 0.6 = toe off) and cycle times of the left and right leg.

    Parameters
    ----------
    tau : ndarray, shape (n_frames,)
        Gait-cycle time (cycles, increasing; left heel strike at whole numbers).

    Returns
    -------
    p_left, p_right : ndarray, shape (n_frames,)
    t_left, t_right : ndarray, shape (n_frames,)
        Cycle time within each leg's own cycle (0 at its heel strike), in [0, 1).
    h, d : float
        Right heel strike and double-support share of the cycle.
    """
    d = style.double_support
    h = style.left_single_support + d
    t_left = np.mod(tau, 1.0)
    t_right = np.mod(tau - h, 1.0)

    def warp(t, stance):
        return np.where(t < stance, t / stance * _TOE_OFF_P,
                        _TOE_OFF_P + (t - stance) / (1 - stance) * (1 - _TOE_OFF_P))

    return warp(t_left, h + d), warp(t_right, 1 - h + d), t_left, t_right, h, d


def _anchor_weight(t, single_end, d):
    """Share of the body's support on one leg: 0 -> 1 in its first double support, 1 in its
    single support, 1 -> 0 in its second double support, 0 in swing. ``t`` is the leg's own cycle
    time, ``single_end`` the time its second double support begins."""
    w = np.zeros_like(t)
    w = np.where(t < d, _smoothstep(t / d), w)
    w = np.where((t >= d) & (t < single_end), 1.0, w)
    w = np.where((t >= single_end) & (t < single_end + d), 1.0 - _smoothstep((t - single_end) / d), w)
    return w


def _periodic(keys, p):
    x = np.array([k[0] for k in keys] + [1.0])
    y = np.array([k[1] for k in keys] + [keys[0][1]])
    return CubicSpline(x, y, bc_type="periodic")(np.mod(p, 1.0))


def _knee_curve(p, rest, load, swing):
    keys = ((0.0, rest), (0.13, rest + load), (0.38, rest + 0.15 * load + 1.0),
            (0.6, rest + 0.62 * (swing - rest)), (0.72, swing), (0.86, rest + 0.45 * (swing - rest)),
            (0.95, rest + 1.0))
    return np.maximum(_periodic(keys, p), 0.5)


def _smooth_noise(rng, n, n_series, sigma_frames, amplitude):
    """Low-pass Gaussian noise, shape (n, n_series), standard deviation about ``amplitude``."""
    if amplitude <= 0 or n == 0:
        return np.zeros((n, n_series))
    white = rng.standard_normal((n + 8 * int(sigma_frames) + 8, n_series))
    smooth = gaussian_filter1d(white, sigma_frames, axis=0, mode="wrap")
    smooth /= max(float(smooth.std()), _EPS)
    start = 4 * int(sigma_frames) + 4
    return amplitude * smooth[start:start + n]


# ---------------------------------------------------------------------------------------------
# kinematics

def _fk(root_pos, local):
    """World positions (F, J, 3) and rotations (F, J, 3, 3) of the canonical joints."""
    n = local.shape[0]
    pos = np.empty((n, len(CANONICAL_JOINTS), 3))
    rot = np.empty((n, len(CANONICAL_JOINTS), 3, 3))
    for j, p in enumerate(CANONICAL_PARENTS):
        if p < 0:
            rot[:, j] = local[:, j]
            pos[:, j] = root_pos
        else:
            rot[:, j] = rot[:, p] @ local[:, j]
            pos[:, j] = pos[:, p] + _apply(rot[:, p], _OFFSETS[j])
    return pos, rot


def _pivot_type(p, heel_off):
    """True where the stance foot pivots on the ball (after heel-off), False on the heel."""
    return np.mod(p, 1.0) >= heel_off


def _foot_pitch(p, style):
    """World pitch of the foot over the whole cycle (degrees, toes up +).

    Stance: heel rocker (``heel_pitch`` -> 0 by p = 0.1, pivot on the heel), flat foot, toe
    rocker (0 -> ``-toe_pitch`` from heel-off to toe off, pivot on the ball). Swing: from the
    toe-off pitch back to ``heel_pitch`` by p = 0.95, plus ``ankle_swing`` of extra dorsiflexion
    in mid swing. The ankle angle is whatever puts the foot there: driving the foot's *world*
    pitch (not the ankle's angle to the shank) is what keeps the toes off the ground after toe off
    and the sole on it in stance, whatever the hip and knee do."""
    p = np.mod(p, 1.0)
    rocker = style.heel_pitch * (1 - _smoothstep(p / 0.1))
    push = -style.toe_pitch * _smoothstep((p - style.heel_off) / (_TOE_OFF_P - style.heel_off))
    s = (p - _TOE_OFF_P) / (0.95 - _TOE_OFF_P)
    swing = (-style.toe_pitch + (style.toe_pitch + style.heel_pitch) * _smoothstep(s)
             + style.ankle_swing * np.sin(np.pi * np.clip(s, 0, 1)))
    return np.where(p < 0.1, rocker, np.where(p < style.heel_off, 0.0, np.where(p < _TOE_OFF_P, push, swing)))


def _stance_blend(p):
    """1 in stance, fading out over [0.6, 0.68] after toe off and in over [0.92, 1) before heel
    strike: the weight of the roll-over foot orientation against the swing ankle curve."""
    p = np.mod(p, 1.0)
    out = 1.0 - _smoothstep((p - _TOE_OFF_P) / 0.08)
    return np.where(p >= 0.92, _smoothstep((p - 0.92) / 0.08), out)


def _heel_rise(ball, hip, knee, theta0, free, yaw, l1, l2, theta_max=70.0, n_grid=71):
    """Toes-down pitch of a foot pivoting on a planted ball that lets the knee keep its curve.

    In late stance the body has moved on over the foot; with the foot's profile pitch the leg
    would have to straighten to keep the ball planted, then snap back to the curve's bent knee at
    toe off. Walkers raise the heel instead, so the foot is pitched (toes down) just enough that
    the hip-ankle distance is what the knee curve gives, never less than the profile's pitch.

    Parameters
    ----------
    ball : ndarray, shape (3,)
        Planted ball (toe joint) position.
    hip : ndarray, shape (F, 3)
        Hip joint positions.
    knee : ndarray, shape (F,)
        Knee flexion of the curve, degrees.
    theta0 : ndarray, shape (F,)
        Profile pitch, degrees toes down (0 = flat).
    free : ndarray of bool, shape (F,)
        Frames where the heel may rise (not in loading response).
    yaw : float
        Foot heading, degrees.

    Returns
    -------
    ndarray, shape (F,)
        Toes-down pitch in degrees, >= ``theta0``.
    """
    want = np.sqrt(l1 ** 2 + l2 ** 2 + 2 * l1 * l2 * np.cos(np.radians(knee)))
    frac = np.linspace(0.0, 1.0, n_grid)
    theta = theta0[:, None] + frac[None, :] * np.maximum(theta_max - theta0, 0.0)[:, None]  # (F, G)
    r = _ry(yaw)
    offs = _apply(_rx(theta), _BALL)  # (F, G, 3), foot frame
    ankle = ball - np.einsum("ij,fgj->fgi", r, offs)
    dist = np.linalg.norm(ankle - hip[:, None, :], axis=2)  # (F, G)
    ok = dist <= want[:, None]
    first = np.where(ok.any(axis=1), np.argmax(ok, axis=1), n_grid - 1)
    rows = np.arange(len(knee))
    # linear interpolation between the last grid pitch that is too far and the first that is not
    k1 = np.maximum(first - 1, 0)
    d0, d1 = dist[rows, k1], dist[rows, first]
    t = np.where((first > 0) & (d0 > d1), np.clip((d0 - want) / np.maximum(d0 - d1, 1e-12), 0, 1), 1.0)
    out = theta[rows, k1] + t * (theta[rows, first] - theta[rows, k1])
    out = np.where(ok[:, 0], theta0, out)
    return np.where(free, np.maximum(out, theta0), theta0)


def _two_bone_ik(hip_world, r_parent, l_hip, target, l1, l2, reach):
    """Hip and knee local rotations that put the ankle at ``target``.

    Parameters
    ----------
    hip_world : ndarray, shape (F, 3)
        World position of the hip joint.
    r_parent : ndarray, shape (F, 3, 3)
        World rotation of the pelvis.
    l_hip : ndarray, shape (F, 3, 3)
        Current hip local rotation (sets the knee's swivel plane).
    target : ndarray, shape (F, 3)
    l1, l2 : float
        Thigh and shank lengths (both rest offsets point straight down).
    reach : float
        Largest hip-ankle distance allowed (keeps the knee a little bent).

    Returns
    -------
    l_hip_new, l_knee_new : ndarray, shape (F, 3, 3)
    """
    v = target - hip_world
    dist = np.clip(np.linalg.norm(v, axis=1), abs(l1 - l2) + 1e-6, reach)
    cos_k = np.clip((dist ** 2 - l1 ** 2 - l2 ** 2) / (2 * l1 * l2), -1.0, 1.0)
    knee = np.degrees(np.arccos(cos_k))
    l_knee = _rx(knee)
    r_hip = r_parent @ l_hip
    leg = _apply(r_hip, np.array([0.0, -l1, 0.0]) + _apply(l_knee, np.array([0.0, -l2, 0.0])))
    # smallest rotation that turns the current leg vector onto the target direction
    u = leg / np.linalg.norm(leg, axis=1, keepdims=True)
    w = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), _EPS)
    axis = np.cross(u, w)
    s = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(s, np.sum(u * w, axis=1))
    rotvec = np.where(s[:, None] > 1e-12, axis / np.maximum(s, 1e-12)[:, None] * angle[:, None], 0.0)
    r_delta = Rotation.from_rotvec(rotvec).as_matrix()
    return _tr(r_parent) @ r_delta @ r_hip, l_knee


# ---------------------------------------------------------------------------------------------

def _check_options(speed, step_length, noise, duration, fps, seed):
    vals = {"seed": seed, "speed": speed, "step_length": step_length, "noise": noise,
            "duration": duration, "fps": fps}
    out = {}
    for key, v in vals.items():
        low, high, integer = OPTION_RANGES[key]
        out[key] = check_range(key, v, low, high, integer=integer)
    return out


def _style(style):
    if isinstance(style, GaitStyle):
        return style
    if style not in STYLES:
        raise ParameterError(f"unknown walking style {style!r}; the styles are {', '.join(STYLES)}")
    return STYLES[style]


def generate(style: str | GaitStyle = "neutral", *, seed: int = 0, speed: float = 1.0, step_length: float = 1.0,
             noise: float | None = None, duration: float = 8.0, fps: float = 30) -> BvhData:
    """A procedural walk in a named style, as BVH data on the canonical skeleton.

    Parameters
    ----------
    style : str or GaitStyle
        A key of :data:`STYLES` (``neutral``, ``limp-left``, ``old``, ``happy``, ``sad``,
        ``angry``) or a style of one's own.
    seed : int in [0, 2**31 - 1]
        Random stream of the clip's variation (start phase, noise); the style name is mixed in.
    speed : float in [0.5, 2]
        Multiplies the style's cadence.
    step_length : float in [0.5, 1.5]
        Multiplies the hip flexion swing, hence the step length.
    noise : float in [0, 5], optional
        Degrees of smooth joint-angle noise (the style's default when None); also scales the
        cycle-to-cycle variation of cadence (2% per degree) and amplitude (3% per degree).
    duration : float in [1, 600]
        Seconds; ``duration * fps`` is at most :data:`MAX_FRAMES`.
    fps : float in [20, 240]
        Frames per second.

    Returns
    -------
    BvhData
        20 joints named as the canonical slots; the root has position and rotation channels,
        every other joint ``Zrotation Xrotation Yrotation``; zero-offset End Sites under the head,
        hands and toes. The figure walks along +Z, Y up, in metres. ``write_bvh`` writes it as a
        valid BVH file.

    Raises
    ------
    ParameterError
        For an unknown style or an option outside its range (the message gives the range).
    """
    st = _style(style)
    opts = _check_options(speed, step_length, st.noise if noise is None else noise, duration, fps, seed)
    fps = opts["fps"]
    n_out = max(2, int(round(opts["duration"] * fps)))
    if n_out > MAX_FRAMES:
        raise ParameterError(f"duration x fps must be at most {MAX_FRAMES} frames (e.g. 600 s at 60 fps), "
                             f"got {opts['duration']:g} s at {fps:g} fps = {n_out} frames")
    rng = np.random.default_rng([opts["seed"], zlib.crc32(st.name.encode())])
    clock = _timing(st, opts, rng, n_out)
    local, legs, tilt = _joint_angles(st, opts, clock)
    n = clock["n"]
    _, rot0 = _fk(np.zeros((n, 3)), local)
    _set_feet(local, rot0, legs, n)
    pos0, _ = _fk(np.zeros((n, 3)), local)
    root = _root_travel(st, pos0, legs, n)
    l1 = float(np.linalg.norm(_OFFSETS[_J["l_knee"]]))
    l2 = float(np.linalg.norm(_OFFSETS[_J["l_ankle"]]))
    reach = math.sqrt(l1 ** 2 + l2 ** 2 + 2 * l1 * l2 * math.cos(math.radians(1.0)))
    for side, g in legs.items():
        g["target"] = _ankle_targets(st, side, g, root, local, fps, l1, l2)
    _solve_legs(st, root, local, legs, fps, clock["cyc_rate"], l1, l2, reach)
    _, rot1 = _fk(root, local)
    _set_feet(local, rot1, legs, n)
    return _channels(local, root, clock["pad"], n_out, fps)


# The stages of :func:`generate`, in order. ``legs`` maps "l"/"r" to a dict of that leg's curves
# (phase ``p``, anchor weight ``w``, angles, foot orientation...), filled in stage by stage.

def _timing(st, opts, rng, n_out) -> dict:
    """Cadence with smooth cycle-to-cycle variation, a random start phase, both legs' phases, the
    per-cycle amplitude drift and the joint-angle noise, over the clip padded by a cycle."""
    fps, noise = opts["fps"], opts["noise"]
    cyc_rate = st.cadence / 120.0 * opts["speed"]  # cycles per second
    # one cycle more on either side, cut off at the end: every stance and swing in the clip is
    # then whole, so footprints and the corrections that fade in and out never meet an edge
    pad = int(math.ceil(fps / cyc_rate))
    n = n_out + 2 * pad
    rate = cyc_rate * (1 + 0.02 * _smooth_noise(rng, n, 1, fps * 1.2, noise)[:, 0])
    tau = rng.uniform(0, 1) + np.concatenate([[0.0], np.cumsum(rate[:-1]) / fps])
    p_l, p_r, t_l, t_r, h, d = _leg_phases(tau, st)
    amp = 1 + 0.03 * _smooth_noise(rng, n, 4, fps / cyc_rate * 0.8, noise)  # per-cycle amplitude drift
    jitter = _smooth_noise(rng, n, 12, fps * 0.12, noise)  # joint-angle noise, degrees
    return dict(n=n, pad=pad, cyc_rate=cyc_rate, tau=tau, p_l=p_l, p_r=p_r, t_l=t_l, t_r=t_r, h=h, d=d,
                amp=amp, jitter=jitter, fps=fps)


def _leg_angles(st, opts, c) -> dict:
    """Hip flexion, knee flexion, anchor weights and hip adduction of both legs (degrees)."""
    amp, jitter = c["amp"], c["jitter"]
    hip_keys_mean = np.mean([k[1] for k in _HIP_KEYS])
    hip_scale = st.hip_range * opts["step_length"]

    def hip_flex(p, extra_scale, a):
        base = _periodic(_HIP_KEYS, p)
        return hip_keys_mean + st.hip_offset + (base - hip_keys_mean) * hip_scale * extra_scale * a

    hip_l = hip_flex(c["p_l"], st.left_hip_range, amp[:, 0]) + jitter[:, 0]
    hip_r = hip_flex(c["p_r"], st.right_hip_range, amp[:, 1]) + jitter[:, 1]
    kl = [st.knee_rest if st.left_knee_rest is None else st.left_knee_rest,
          st.knee_load if st.left_knee_load is None else st.left_knee_load,
          st.knee_swing if st.left_knee_swing is None else st.left_knee_swing]
    knee_l = np.maximum(_knee_curve(c["p_l"], *kl) * (1 + 0.5 * (amp[:, 2] - 1)) + 0.5 * jitter[:, 2], 0.5)
    knee_r = np.maximum(_knee_curve(c["p_r"], st.knee_rest, st.knee_load, st.knee_swing)
                        * (1 + 0.5 * (amp[:, 3] - 1)) + 0.5 * jitter[:, 3], 0.5)
    w_l = _anchor_weight(c["t_l"], c["h"], c["d"])
    w_r = _anchor_weight(c["t_r"], 1 - c["h"], c["d"])
    swing_l = 1 - _stance_blend(c["p_l"])
    swing_r = 1 - _stance_blend(c["p_r"])
    # hip adduction in stance carries the pelvis over the stance foot
    add_l = st.hip_abduction * w_l - st.swing_abduction[0] * swing_l
    add_r = st.hip_abduction * w_r - st.swing_abduction[1] * swing_r
    return {
        "l": dict(hip=hip_l, knee=knee_l, add=add_l, p=c["p_l"], w=w_l, sign=1.0, jit=jitter[:, 10], swing=swing_l),
        "r": dict(hip=hip_r, knee=knee_r, add=add_r, p=c["p_r"], w=w_r, sign=-1.0, jit=jitter[:, 11], swing=swing_r),
        "hip_keys_mean": hip_keys_mean,
    }


def _joint_angles(st, opts, c):
    """Every joint's local rotation but the feet's: pelvis, trunk, head, arms and legs.

    Returns
    -------
    local : ndarray, shape (n, J, 3, 3)
    legs : dict
    tilt : ndarray, shape (n,)
        Pelvis tilt, degrees.
    """
    n, tau, jitter, fps = c["n"], c["tau"], c["jitter"], c["fps"]
    angles = _leg_angles(st, opts, c)
    hip_keys_mean = angles.pop("hip_keys_mean")
    legs = angles
    hip_l, hip_r = legs["l"]["hip"], legs["r"]["hip"]
    w_l, w_r = legs["l"]["w"], legs["r"]["w"]
    # --- pelvis, trunk, head (degrees)
    neutral_half_range = (max(k[1] for k in _HIP_KEYS) - min(k[1] for k in _HIP_KEYS)) / 2
    yaw = -st.pelvis_yaw * (hip_l - hip_r) / (2 * neutral_half_range) + 0.5 * jitter[:, 4]
    roll = (st.pelvis_roll * gaussian_filter1d(w_l - w_r, fps * 0.03 + 0.5, mode="nearest")
            + st.left_hip_hike * gaussian_filter1d(legs["l"]["swing"], fps * 0.03 + 0.5, mode="nearest"))
    tilt = st.pelvis_tilt + 1.5 * np.cos(4 * np.pi * tau) * st.pelvis_tilt / 3 + 0.3 * jitter[:, 5]
    lean = st.trunk_lean + 0.5 * jitter[:, 6]
    lateral = st.trunk_lateral * gaussian_filter1d(w_l - w_r, fps * 0.05 + 0.5, mode="nearest")
    head = st.head_pitch + 0.7 * jitter[:, 7]

    local = np.broadcast_to(np.eye(3), (n, len(CANONICAL_JOINTS), 3, 3)).copy()
    local[:, _J["hips"]] = _mm(_ry(yaw), _rx(tilt), _rz(roll))
    # trunk: world lean, counter-rotation of the thorax, lateral lean toward the left in left stance
    local[:, _J["spine"]] = _mm(_ry(-1.6 * yaw), _rx(lean - tilt), _rz(-lateral - 0.8 * roll))
    local[:, _J["neck"]] = _mm(_ry(0.4 * yaw), _rx(0.35 * head))
    # the eyes keep level: the head takes back most of the trunk's lean
    local[:, _J["head"]] = _rx(0.65 * head - 0.7 * lean)
    # arms swing with the opposite leg, against gravity's pull relative to the leaning thorax
    for side, opp, sign, k in (("l", hip_r, 1.0, 8), ("r", hip_l, -1.0, 9)):
        swing = st.arm_swing * (opp - hip_keys_mean - st.hip_offset) / neutral_half_range + jitter[:, k]
        local[:, _J[f"{side}_shoulder"]] = _mm(_rz(sign * st.arm_abduction), _rx(-swing - lean))
        elbow = st.elbow_flex + st.elbow_swing * np.maximum(swing, 0) + 0.5 * jitter[:, k + 2]
        local[:, _J[f"{side}_elbow"]] = _rx(-np.maximum(elbow, 0.0))
        local[:, _J[f"{side}_wrist"]] = _rx(-0.3 * elbow)
    for side, g in legs.items():
        # thigh world pitch follows the curve: the local hip angle takes back the pelvis tilt
        local[:, _J[f"{side}_hip"]] = _mm(_rz(-g["sign"] * g["add"]), _rx(-g["hip"] - tilt))
        local[:, _J[f"{side}_knee"]] = _rx(g["knee"])
        stance = np.mod(g["p"], 1.0) < _TOE_OFF_P
        # noise on the foot only in swing: a planted foot's sole stays on the ground
        pitch = _foot_pitch(g["p"], st) + np.where(stance, 0.0, 0.5 * g["jit"] * (1 - _stance_blend(g["p"])))
        g["pitch"] = pitch
        g["foot_world"] = _mm(_ry(np.full(n, g["sign"] * _TOE_OUT)), _rx(-pitch))
        g["blend"] = _stance_blend(g["p"])
    return local, legs, tilt


def _set_feet(local, rot, legs, n) -> None:
    """Ankle and toe rotations from each foot's world orientation under its shank's (in place)."""
    for side, g in legs.items():
        shank = rot[:, _J[f"{side}_knee"]]
        foot = g["foot_world"]
        local[:, _J[f"{side}_ankle"]] = _tr(shank) @ foot
        flat = _ry(np.full(n, g["sign"] * _TOE_OUT))
        local[:, _J[f"{side}_toe"]] = _tr(foot) @ _slerp(foot, flat, g["blend"])


def _root_travel(st, pos0, legs, n) -> np.ndarray:
    """The root's path, shape (n, 3), from the stance foot's pivot (root at the origin in ``pos0``)."""
    delta_xz = np.zeros((n, 2))
    root_y = np.zeros(n)
    for side, g in legs.items():
        a = pos0[:, _J[f"{side}_ankle"]]
        heel = a + _apply(g["foot_world"], _HEEL)
        ball = pos0[:, _J[f"{side}_toe"]]
        on_ball = _pivot_type(g["p"], st.heel_off)
        piv = np.where(on_ball[:, None], ball, heel)
        piv_prev = np.where(on_ball[1:, None], ball[:-1], heel[:-1])
        delta_xz[1:] -= g["w"][1:, None] * (piv[1:] - piv_prev)[:, [0, 2]]
        root_y -= g["w"] * np.minimum(heel[:, 1], ball[:, 1])
        g["heel0"], g["ball0"], g["on_ball"], g["ankle0"] = heel, ball, on_ball, a
    root = np.zeros((n, 3))
    root[:, [0, 2]] = np.cumsum(delta_xz, axis=0)
    root[:, 1] = root_y
    return root


def _stances(stance, n):
    """First and last frames of every stance, and each one's neighbouring swing bounds."""
    starts = np.flatnonzero(stance & ~np.concatenate([[False], stance[:-1]]))
    ends = np.flatnonzero(stance & ~np.concatenate([stance[1:], [False]]))
    # swing frames between one stance and the next (the clip is padded, so every stance in
    # it has both neighbours); a window must never reach into another cycle's swing
    prev_end = {s: (ends[ends < s].max() if np.any(ends < s) else -1) for s in starts}
    next_start = {e: (starts[starts > e].min() if np.any(starts > e) else n) for e in ends}
    return starts, ends, prev_end, next_start


def _stance_targets(st, side, g, root, local, p, stances, ankle_orig, l1, l2):
    """Ankle targets that roll each stance foot over its footprint, and the corrections that fade
    the swing in and out of them; updates the leg's pitch and pivot in place."""
    starts, ends, prev_end, next_start = stances
    n = len(p)
    flat = _ry(g["sign"] * _TOE_OUT)
    target = ankle_orig.copy()
    corr_after = np.zeros((n, 3))
    corr_before = np.zeros((n, 3))
    for s, e in zip(starts, ends):
        pivot_ball = g["on_ball"][s]
        q = root[s] + (g["ball0"][s] if pivot_ball else g["heel0"][s])
        q[1] = 0.0
        ankle_flat = q - flat @ (_BALL if pivot_ball else _HEEL)
        q_heel = ankle_flat + flat @ _HEEL
        q_ball = ankle_flat + flat @ _BALL
        idx = np.arange(s, e + 1)
        raised = _heel_rise(q_ball, root[idx] + _apply(local[idx, _J["hips"]], _OFFSETS[_J[f"{side}_hip"]]),
                            g["knee"][idx], -g["pitch"][idx], p[idx] >= 0.15, g["sign"] * _TOE_OUT, l1, l2)
        lifted = raised > -g["pitch"][idx] + 1e-9
        # the TO pitch the swing starts from changes by as much: fade the difference out
        g["pitch"][idx] = -raised
        g["on_ball"][idx] |= lifted
        r_st = _mm(_ry(np.full(len(idx), g["sign"] * _TOE_OUT)), _rx(raised))
        on_ball = g["on_ball"][idx]
        tgt = np.where(on_ball[:, None], q_ball - _apply(r_st, _BALL), q_heel - _apply(r_st, _HEEL))
        target[idx] = tgt
        # the correction fades out in early swing and in before the next heel strike
        after = np.arange(e + 1, next_start[e])
        after = after[(p[after] >= _TOE_OFF_P) & (p[after] < 0.72)]
        corr_after[after] = (tgt[-1] - ankle_orig[e]) * (1 - _smoothstep((p[after] - _TOE_OFF_P) / 0.12))[:, None]
        extra = raised[-1] - float(-_foot_pitch(np.array([p[e]]), st)[0])
        g["pitch"][after] -= extra * (1 - _smoothstep((p[after] - _TOE_OFF_P) / 0.12))
        before = np.arange(prev_end[s] + 1, s)
        before = before[p[before] >= 0.86]
        corr_before[before] = (tgt[0] - ankle_orig[s]) * _smoothstep((p[before] - 0.86) / 0.12)[:, None]
    return target, corr_after, corr_before


def _toe_clearance(st, g, target, p, swing, fps) -> None:
    """Where the swing foot would come closer to the ground than a bump of up to 2.5 cm over the
    swing, lift the ankle target (the IK then bends hip and knee more); in place."""
    low = target[:, 1] + np.minimum(_apply(g["foot_world"], _HEEL)[:, 1], _apply(g["foot_world"], _BALL)[:, 1])
    s = np.clip((p - _TOE_OFF_P) / (1 - _TOE_OFF_P), 0, 1)
    need = np.where(swing, np.maximum(0.0, st.toe_clearance * np.sin(np.pi * s) - low), 0.0)
    if np.any(need > 0):
        k = max(1, int(fps * 0.04))
        lift = gaussian_filter1d(maximum_filter1d(need, 6 * k + 1), k, mode="nearest")
        # in at once after toe off (a stiff knee's toes would scrape the ground before any
        # fade-in finished), out before heel strike
        fade = 1 - _smoothstep((p - 0.9) / 0.1)
        # whatever the fade leaves, never below the ground (fast or noisy walks land early)
        lift = np.maximum(lift * fade, np.maximum(0.0, -low))
        target[:, 1] += np.where(swing, lift, 0.0)


def _landing(g, target, p, starts, prev_end) -> None:
    """Over the last tenth of the swing the ankle follows a cubic from where it is (position and
    velocity) to its first stance position, arriving at rest, so that a fast walk's foot does not
    hit its footprint at full speed and stop within one frame; in place."""
    for s0 in starts:
        pre = np.arange(prev_end[s0] + 1, s0)
        pre = pre[p[pre] >= 0.9]
        if len(pre) == 0 or pre[0] < 2:
            continue
        f0 = pre[0] - 1
        p0, v0, p1 = target[f0], target[f0] - target[f0 - 1], target[s0]
        m = s0 - f0
        u = (np.arange(1, m) / m)[:, None]
        h00, h10, h01 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u, -2 * u ** 3 + 3 * u ** 2
        target[f0 + 1:s0] = h00 * p0 + h10 * (v0 * m) + h01 * p1
        # the sole stays above the ground on the way down
        fw = g["foot_world"][f0 + 1:s0]
        low = target[f0 + 1:s0, 1] + np.minimum(_apply(fw, _HEEL)[:, 1], _apply(fw, _BALL)[:, 1])
        target[f0 + 1:s0, 1] += np.maximum(0.0, -low)


def _ankle_targets(st, side, g, root, local, fps, l1, l2) -> np.ndarray:
    """Footprints and the ankle target of one leg at every frame, shape (n, 3)."""
    n = len(root)
    p = np.mod(g["p"], 1.0)
    stance = p < _TOE_OFF_P
    ankle_orig = root + g["ankle0"]
    stances = _stances(stance, n)
    target, corr_after, corr_before = _stance_targets(st, side, g, root, local, p, stances, ankle_orig, l1, l2)
    g["foot_world"] = _mm(_ry(np.full(n, g["sign"] * _TOE_OUT)), _rx(-g["pitch"]))
    swing = ~stance
    target[swing] = ankle_orig[swing] + corr_after[swing] + corr_before[swing]
    _toe_clearance(st, g, target, p, swing, fps)
    _landing(g, target, p, stances[0], stances[2])
    return target


def _solve_legs(st, root, local, legs, fps, cyc_rate, l1, l2, reach) -> None:
    """Lower the root where a target would need a straight knee (a leading leg reaching for the
    ground at heel strike), spread over a tenth of a cycle either side so that the body sinks into
    double support as a walker's does, then solve both legs by two-bone IK; in place."""
    n = len(root)
    r_pelvis = local[:, _J["hips"]]
    drop = np.zeros(n)
    for side, g in legs.items():
        hip_w = root + _apply(r_pelvis, _OFFSETS[_J[f"{side}_hip"]])
        v = g["target"] - hip_w
        horiz = np.sum(v[:, [0, 2]] ** 2, axis=1)
        need = -v[:, 1] - np.sqrt(np.maximum(reach ** 2 - horiz, 0.0))
        drop = np.maximum(drop, need)
    if np.any(drop > 0):
        k = max(1.0, 0.05 * fps / cyc_rate)
        drop = gaussian_filter1d(maximum_filter1d(np.maximum(drop, 0), 2 * int(k) + 1), k, mode="nearest")
        root[:, 1] -= drop
    log.debug("%s: root lowered by up to %.1f mm for reach", st.name, 1000 * float(drop.max(initial=0)))
    for side, g in legs.items():
        hip_w = root + _apply(r_pelvis, _OFFSETS[_J[f"{side}_hip"]])
        lh, lk = _two_bone_ik(hip_w, r_pelvis, local[:, _J[f"{side}_hip"]], g["target"], l1, l2, reach)
        local[:, _J[f"{side}_hip"]] = lh
        local[:, _J[f"{side}_knee"]] = lk


def _channels(local, root, pad, n_out, fps) -> BvhData:
    """BVH channels of the frames kept, the walk starting above the origin."""
    local = local[pad:pad + n_out]
    root = root[pad:pad + n_out] - np.array([root[pad, 0], 0.0, root[pad, 2]])
    n = n_out
    names = list(CANONICAL_JOINTS)
    channels: list[tuple[str, ...]] = [("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")]
    channels += [("Zrotation", "Xrotation", "Yrotation")] * (len(names) - 1)
    euler = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_euler("ZXY", degrees=True).reshape(n, -1, 3)
    motion = np.concatenate([root, euler.reshape(n, -1)], axis=1)
    end_sites = [(_J[j], np.zeros(3)) for j in ("head", "l_hand", "r_hand", "l_toe", "r_toe")]
    return BvhData(names, list(CANONICAL_PARENTS), _OFFSETS.copy(), channels, end_sites, 1.0 / fps, motion)
