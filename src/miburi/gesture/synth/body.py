"""The articulated 2-D body: proportions, pose keys and forward kinematics.

Every part is a rigid (or foreshortened = affine) sprite attached at its proximal joint; FK turns
per-frame pose keys into one 2x3 local->image matrix per part and frame, which is exactly what
the renderer warps with and what the ground truth stores. Arms and legs use 2-link IK so the
choreography can speak in hand targets rather than joint angles.

Conventions: image x right, y down; a bone's local axis is +y (from joint to child), so R(theta)
turns (0, 1) into (-sin, cos). Limb keys use "out/down" coordinates, mirrored per side s (the
image side of the limb: -1 for the person's right), in units of body height H, relative to the
shoulder (arms). Hand angles are "outward angles": 0 fingers down, pi/2 outward, pi up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from miburi.gesture.synth.people import Person

PERSON_PARTS: tuple[str, ...] = (
    "hair_back", "thigh_r", "shin_r", "foot_r", "thigh_l", "shin_l", "foot_l", "hips", "torso",
    "neck", "head", "face", "hair", "upper_arm_r", "forearm_r", "hand_r",
    "upper_arm_l", "forearm_l", "hand_l",
)
SIDES = {"r": -1, "l": 1}
ARM_KEYS = {"x": 0.03, "y": 0.30, "lu": 1.0, "lf": 1.0, "h": 0.0, "hw": 0.0, "hs": 1.0, "e": 0.5}
BODY_KEYS = {"px": 0.0, "py": 0.0, "lean": 0.0, "bend": 0.0, "hroll": 0.0, "hyaw": 0.0,
             "hpitch": 0.0, "tl": 1.0, "fl.x": 0.0, "fl.y": 0.0, "fr.x": 0.0, "fr.y": 0.0}


@dataclass(frozen=True)
class BodyDims:
    """Segment lengths and radii in pixels for one person at one frame size."""

    H: float
    torso: float
    neck: float
    head_rx: float
    head_ry: float
    shoulder_span: float
    shoulder_drop: float
    hip_span: float
    hip_drop: float
    thigh: float
    shin: float
    foot_h: float
    upper: float
    fore: float
    hand: float
    arm_r: float
    fore_r: float
    leg_r: float
    waist: float

    @classmethod
    def of(cls, person: Person, frame_h: int) -> "BodyDims":
        H, p = person.height * frame_h, person.prop
        g = p["girth"]
        return cls(
            H=H, torso=0.29 * H * p["torso"], neck=0.034 * H, head_rx=0.047 * H * p["head"],
            head_ry=0.063 * H * p["head"], shoulder_span=0.20 * H * p["shoulders"],
            shoulder_drop=0.028 * H, hip_span=0.095 * H * p["hips"], hip_drop=0.035 * H,
            thigh=0.245 * H * p["legs"], shin=0.235 * H * p["legs"], foot_h=0.022 * H,
            upper=0.165 * H * p["arms"], fore=0.145 * H * p["arms"], hand=0.092 * H * p["arms"],
            arm_r=0.027 * H * g, fore_r=0.021 * H * g, leg_r=0.042 * H * g, waist=0.08 * H * g,
        )

    def rest_keys(self) -> dict[str, float]:
        keys = dict(BODY_KEYS)
        for k in "dn":
            keys.update({f"{k}.{n}": v for n, v in ARM_KEYS.items()})
            keys[f"{k}.y"] = 0.975 * (self.upper + self.fore) / self.H
        return keys

    def landmark(self, name: str) -> tuple[float, float]:
        """A point on the body in arm out/down units relative to a shoulder (rest posture)."""
        sh_y = -self.torso + self.shoulder_drop  # shoulder height relative to the pelvis
        inward = -self.shoulder_span / 2
        y_neck_top = -self.torso - self.neck
        pts = {
            "mouth": (inward, y_neck_top - 0.33 * self.head_ry),
            "chin": (inward, y_neck_top),
            "head_top": (inward + 0.3 * self.head_rx, y_neck_top - 1.9 * self.head_ry),
            "chest": (inward + 0.02 * self.H, -0.7 * self.torso),
            "belly": (inward + 0.02 * self.H, -0.3 * self.torso),
        }
        x, y = pts[name]
        return x / self.H, (y - sh_y) / self.H

    def pelvis_at(self, x_px: float, floor_px: float) -> np.ndarray:
        return np.array([x_px, floor_px - self.hip_drop - 0.995 * (self.thigh + self.shin) - self.foot_h])


def mats(pos: np.ndarray, theta: np.ndarray, sx=1.0, sy=1.0) -> np.ndarray:
    """(T,2,3) matrices T(pos) R(theta) S(sx, sy)."""
    T = len(theta)
    c, s = np.cos(theta), np.sin(theta)
    sx = np.broadcast_to(np.asarray(sx, float), (T,))
    sy = np.broadcast_to(np.asarray(sy, float), (T,))
    m = np.zeros((T, 2, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c * sx, -s * sy, s * sx, c * sy
    m[:, :, 2] = pos
    return m


def apply(m: np.ndarray, pt) -> np.ndarray:
    """Map a local point (2,) or per-frame points (T,2) through (T,2,3) matrices."""
    pt = np.broadcast_to(np.asarray(pt, float), (len(m), 2))
    return np.einsum("tij,tj->ti", m[:, :, :2], pt) + m[:, :, 2]


def bone_angle(v: np.ndarray) -> np.ndarray:
    """Image angle theta with R(theta)(0,1) parallel to v."""
    return np.arctan2(-v[:, 0], v[:, 1])


def two_link(root, target, l1, l2, bias) -> tuple[np.ndarray, np.ndarray]:
    """Planar IK. Picks the elbow/knee on the side of `bias` (T,2), with hysteresis so the joint
    never flips while the limb is bent; unreachable targets stretch the limb towards them."""
    d = target - root
    dist = np.linalg.norm(d, axis=1) + 1e-9
    u = d / dist[:, None]
    dist = np.clip(dist, np.abs(l1 - l2) + 1e-3, (l1 + l2) * (1 - 1e-4))
    a = (l1**2 - l2**2 + dist**2) / (2 * dist)
    h = np.sqrt(np.clip(l1**2 - a**2, 0, None))
    n = np.stack([-u[:, 1], u[:, 0]], 1)
    score = np.einsum("ti,ti->t", n, bias) * h  # > 0 favours +n
    sign = np.empty(len(d))
    cur = 1.0 if score[0] >= 0 else -1.0
    for t, sc in enumerate(score):
        if sc * cur < -0.15 * h[t] - 1e-6:  # the other side is clearly better
            cur = -cur
        sign[t] = cur
    joint = root + a[:, None] * u + (sign * h)[:, None] * n
    return joint, root + dist[:, None] * u


@dataclass
class Rig:
    """Per-frame local->image matrices (before sprite origins) and a few tracked points."""

    frames: dict[str, np.ndarray]
    points: dict[str, np.ndarray]


def forward(dims: BodyDims, pelvis0: np.ndarray, dominant: int, k: dict[str, np.ndarray]) -> Rig:
    H, T = dims.H, len(k["px"])
    out: dict[str, np.ndarray] = {}
    pts: dict[str, np.ndarray] = {}
    pelvis = pelvis0[None, :] + np.stack([k["px"], k["py"]], 1) * H
    lean, zero = k["lean"], np.zeros(T)
    out["torso"] = mats(pelvis, lean, 1.0, 1.0 - k["bend"])
    out["hips"] = mats(pelvis, 0.3 * lean)
    neck_base = apply(out["torso"], (0.0, -dims.torso))
    neck_ang = lean + 0.5 * k["hroll"]
    out["neck"] = mats(neck_base, neck_ang)
    neck_top = apply(out["neck"], (0.0, -dims.neck))
    hang = lean + k["hroll"]
    yaw, pitch = k["hyaw"], k["hpitch"]
    out["head"] = mats(neck_top, hang, 1 - 0.07 * np.abs(yaw), 1 - 0.05 * np.abs(pitch))
    out["hair"] = out["hair_back"] = out["head"]
    face = mats(neck_top, hang)
    shift = np.stack([0.5 * dims.head_rx * yaw, 0.3 * dims.head_ry * pitch], 1)
    face[:, :, 2] = apply(face, shift)
    face[:, :, 0] *= (1 - 0.2 * np.abs(yaw))[:, None]
    face[:, :, 1] *= (1 - 0.12 * np.abs(pitch))[:, None]
    out["face"] = face
    pts["mouth"] = apply(face, (0.0, -0.33 * dims.head_ry))
    for side, s in SIDES.items():
        p = "d" if s == dominant else "n"
        shoulder = apply(out["torso"], (s * dims.shoulder_span / 2, -dims.torso + dims.shoulder_drop))
        off = np.stack([s * k[f"{p}.x"], k[f"{p}.y"]], 1) * H
        c, sn = np.cos(lean), np.sin(lean)
        off = np.stack([c * off[:, 0] - sn * off[:, 1], sn * off[:, 0] + c * off[:, 1]], 1)
        l1, l2 = dims.upper * k[f"{p}.lu"], dims.fore * k[f"{p}.lf"]
        bias = np.stack([s * k[f"{p}.e"], np.ones(T)], 1)
        elbow, wrist = two_link(shoulder, shoulder + off, l1, l2, bias)
        out[f"upper_arm_{side}"] = mats(shoulder, bone_angle(elbow - shoulder), 1.0, k[f"{p}.lu"])
        out[f"forearm_{side}"] = mats(elbow, bone_angle(wrist - elbow), 1.0, k[f"{p}.lf"])
        v = wrist - elbow
        alpha_f = np.unwrap(np.arctan2(s * v[:, 0], v[:, 1]))
        alpha_h = (1 - k[f"{p}.hw"]) * alpha_f + k[f"{p}.h"]
        out[f"hand_{side}"] = mats(wrist, -s * alpha_h, k[f"{p}.hs"], k[f"{p}.hs"])
        pts[f"grip_{side}"] = apply(out[f"hand_{side}"], (0.0, 0.42 * dims.hand))
        hip = apply(out["hips"], (s * dims.hip_span / 2, dims.hip_drop))
        ankle0 = pelvis0 + np.array([s * (dims.hip_span / 2 + 0.012 * H),
                                     dims.hip_drop + 0.995 * (dims.thigh + dims.shin)])
        ankle_t = ankle0[None, :] + np.stack([k[f"f{side}.x"], k[f"f{side}.y"]], 1) * H
        lt = dims.thigh * k["tl"]
        knee, ankle = two_link(hip, ankle_t, lt, np.full(T, dims.shin), np.stack([np.full(T, s), np.zeros(T)], 1))
        out[f"thigh_{side}"] = mats(hip, bone_angle(knee - hip), 1.0, k["tl"])
        out[f"shin_{side}"] = mats(knee, bone_angle(ankle - knee))
        out[f"foot_{side}"] = mats(ankle, zero)
        pts[f"ankle_{side}"] = ankle
    return Rig(out, pts)
