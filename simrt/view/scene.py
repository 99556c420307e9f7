"""The picture of a run in Foxglove's well-known schemas, from a Data buffer.

``Scene(model, look)`` reads, from any Data buffer of that model (the live one of a running
loop, or one a replay has stepped to), each body's state and each wheel's patches, forces
and outputs, and builds:

- ``track(d, t_ns)``: ``foxglove.SceneUpdate`` with entity ``track``: the centreline, both
  rails (the rail-profile origins of the wheel/rail pair, canted) and the sleepers (every
  ``sleeper_m``) as line lists, from ``behind_m`` behind to ``ahead_m`` ahead of the vehicle;
  sent again whenever the vehicle has moved a quarter of ``behind_m`` (``track_due``);
- ``bodies_update(d, t_ns)``: ``foxglove.SceneUpdate`` with one entity per body (carbody,
  bogie frames and rig frames as boxes, wheelsets as two wheels and an axle) and
  ``contact.<wheel>`` entities: a sphere at each patch, an arrow for the wheel's Q
  (vertical, up into the wheel) and one for its Y (lateral, toward the field side when
  Y > 0), ``force_m_per_n`` long per newton, coloured by the adhesion use of the wheel's
  most used patch, |T| / (mu N): green 0, yellow 0.5, red 1 (saturated: sliding);
- ``transforms(d, t_ns)``: ``foxglove.FrameTransforms``, ``world`` -> each body by name, so
  that a 3D panel can follow the carbody.

Frames: ``world`` is the track table's fixed frame (ISO 8855, x along the track's start,
z up), in m. A body's track frame sits on the centreline at its arc length, turned by the
heading and rolled by the cant; its pose in that frame is its state. The lateral
displacement, roll and yaw relative to the track frame are multiplied by ``exaggerate`` so
that millimetres show (1: true scale); the contact points and arrows go with their wheel.
Body sizes are drawn, not modelled (``Look``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from simrt.core import fields as F

WORLD = "world"


@dataclass(frozen=True)
class Look:
    """How the picture is drawn (m, -): exaggeration of the lateral displacement, roll and
    yaw; the stretch of track shown; arrow length per newton; drawn body sizes."""

    exaggerate: float = 20.0
    behind_m: float = 30.0
    ahead_m: float = 90.0
    sleeper_m: float = 0.6
    force_m_per_n: float = 2.0e-5  # 100 kN: a 2 m arrow
    carbody_width_m: float = 2.9
    carbody_height_m: float = 2.6
    carbody_overhang_m: float = 2.5  # beyond the outermost wheelset
    bogie_width_m: float = 2.0
    bogie_height_m: float = 0.35
    wheel_width_m: float = 0.135


def stamp(t_ns: int) -> Timestamp:
    return Timestamp(int(t_ns) // 1_000_000_000, int(t_ns) % 1_000_000_000)


def _color(r, g, b, a=1.0) -> Color:
    return Color(r=r, g=g, b=b, a=a)


def use_color(u: float) -> Color:
    """Adhesion use 0..1: green, yellow at 0.5, red at 1 and above."""
    u = min(max(u, 0.0), 1.0)
    return _color(min(1.0, 2 * u), min(1.0, 2 * (1 - u)), 0.1)


def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _axis(k: int, angle: float):
    h = 0.5 * angle
    q = [math.cos(h), 0.0, 0.0, 0.0]
    q[1 + k] = math.sin(h)
    return tuple(q)


def quat(heading, cant, roll=0.0, pitch=0.0, yaw=0.0):
    """(w, x, y, z) of Rz(heading) Rx(cant) Rz(yaw) Ry(pitch) Rx(roll): the track frame,
    then the body's own rotation in it (``core.rigid.rot``'s order)."""
    q = _qmul(_axis(2, heading), _axis(0, cant))
    return _qmul(_qmul(q, _axis(2, yaw)), _qmul(_axis(1, pitch), _axis(0, roll)))


def _rotate(q, v):
    w, x, y, z = q
    r = _qmul(_qmul(q, (0.0, *v)), (w, -x, -y, -z))
    return np.array(r[1:])


def _pose(p, q) -> Pose:
    return Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(w=q[0], x=q[1], y=q[2], z=q[3]))


def _toward(v) -> tuple:
    """The quaternion turning +x onto the direction v (an arrow's pose)."""
    x, y, z = (float(c) for c in v / (np.linalg.norm(v) or 1.0))
    w = 1.0 + x
    if w < 1e-9:  # opposite: half a turn about z
        return (0.0, 0.0, 0.0, 1.0)
    n = math.sqrt(w * w + y * y + z * z)
    return (w / n, 0.0, -z / n, y / n)


class Scene:
    """Scene messages of one model (see the module docstring)."""

    def __init__(self, model, look: Look = Look()):
        self.look = look
        self.names = list(model.body_names)
        M, lay = model.M, model.layout
        self.bodies = np.array(M.bodies)
        self.ws = np.array(M.wheelsets)
        self.track_table = np.asarray(model.track)
        self.s0, self.ds = float(M.scal[F.M_T_S0]), float(M.scal[F.M_T_DS])
        self.s_track = self.s0 + self.ds * np.arange(self.track_table.shape[0])
        self.at = {k: lay.blocks[k].offset for k in ("state", "out_wheel", "patches",
                                                      "forces", "npatch")}
        self.at_time, self.at_step = int(model.adr[F.A_TIME]), int(model.adr[F.A_STEP])
        wr = model.vehicle.wheelrail
        self.r0 = float(wr.left.r0)
        self.b = float(wr.left.b)  # wheelset centre to the rolling circle (m)
        self.y_rail = float(wr.left.y_rail0)
        self.z_rail = float(wr.left.z_rail0)
        self.n_wheels = 2 * self.ws.shape[0]
        self._sizes()
        self._track_s = None

    # -- geometry ------------------------------------------------------------------------
    def _sizes(self) -> None:
        kind, x = self.bodies[:, F.B_KIND], self.bodies[:, F.B_X_NOM]
        xw = x[kind == F.B_KIND_WHEELSET]
        lk = self.look
        self.size = {}
        for b in range(len(self.names)):
            if kind[b] == F.B_KIND_CARBODY:
                span = 2 * np.abs(xw).max() if xw.size else 0.0
                self.size[b] = (span + 2 * lk.carbody_overhang_m, lk.carbody_width_m,
                                lk.carbody_height_m)
            elif kind[b] == F.B_KIND_BOGIE:
                near = np.abs(xw - x[b])
                half = near[near < 2.5].max() if (near < 2.5).any() else 1.25
                self.size[b] = (2 * half + 2 * self.r0, lk.bogie_width_m, lk.bogie_height_m)
            elif kind[b] == F.B_KIND_FRAME:  # a rig or reference frame: a thin plate
                self.size[b] = (2 * self.r0 + 0.4, 2 * self.b + 0.4, 0.08)

    def _row(self, s: np.ndarray) -> dict[str, np.ndarray]:
        """Centreline x, y, heading and cant at arc lengths s (the table, linear in s)."""
        t = self.track_table
        return {k: np.interp(s, self.s_track, t[:, i]) for k, i in
                (("x", F.T_X), ("y", F.T_Y), ("heading", F.T_HEADING), ("cant", F.T_CANT))}

    def poses(self, d: np.ndarray) -> list[tuple[np.ndarray, tuple]]:
        """Per body its centre (world, m) and orientation (w, x, y, z), exaggerated."""
        xo, e = self.at["state"], self.look.exaggerate
        bodies = self.bodies
        r = self._row(float(d[xo]) + bodies[:, F.B_X_NOM])
        out = []
        for b in range(len(self.names)):
            st = int(bodies[b, F.B_STATE])
            if st < 0:
                q6 = (0.0, 0.0, bodies[b, F.B_Z_NOM], 0.0, 0.0, 0.0)
            else:
                q6 = d[xo + st:xo + st + 6].tolist()
            h, c = float(r["heading"][b]), float(r["cant"][b])
            rel = (q6[F.D_X], e * q6[F.D_Y], q6[F.D_Z])
            pos = np.array([r["x"][b], r["y"][b], 0.0]) + _rotate(quat(h, c), rel)
            pitch = 0.0 if bodies[b, F.B_KIND] == F.B_KIND_WHEELSET else q6[F.D_PITCH]
            out.append((pos, quat(h, c, e * q6[F.D_ROLL], pitch, e * q6[F.D_YAW])))
        return out

    # -- messages ------------------------------------------------------------------------
    def transforms(self, d: np.ndarray, t_ns: int, poses=None) -> FrameTransforms:
        """poses: ``poses(d)`` if the caller has them already."""
        ts = stamp(t_ns)
        poses = self.poses(d) if poses is None else poses
        return FrameTransforms(transforms=[
            FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=name,
                           translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                           rotation=Quaternion(w=q[0], x=q[1], y=q[2], z=q[3]))
            for name, (p, q) in zip(self.names, poses, strict=True)])

    def track_due(self, d: np.ndarray) -> bool:
        """Whether the track window should be sent again (moved by behind_m / 4)."""
        s = float(d[self.at["state"]])
        return self._track_s is None or abs(s - self._track_s) > self.look.behind_m / 4

    def track(self, d: np.ndarray, t_ns: int) -> SceneUpdate:
        lk = self.look
        s = float(d[self.at["state"]])
        self._track_s = s
        sa = np.arange(s - lk.behind_m, s + lk.ahead_m, 1.0)
        ss = np.arange(math.floor((s - lk.behind_m) / lk.sleeper_m) * lk.sleeper_m,
                       s + lk.ahead_m, lk.sleeper_m)

        def lateral(r, y, z):  # points at lateral offset y, height z in the canted frame
            c, h = r["cant"], r["heading"]
            yy, zz = y * np.cos(c) - z * np.sin(c), y * np.sin(c) + z * np.cos(c)
            return np.stack([r["x"] - yy * np.sin(h), r["y"] + yy * np.cos(h), zz], axis=1)

        def pairs(p):  # a strip as line-list pairs
            return np.repeat(p, 2, axis=0)[1:-1]

        ra = self._row(sa)
        rs = self._row(ss)
        z_top = self.z_rail
        centre = pairs(lateral(ra, 0.0, z_top))
        rails = np.concatenate([pairs(lateral(ra, side * self.y_rail, z_top))
                                for side in (1.0, -1.0)])
        half = self.y_rail + 0.6  # a 2.6 m sleeper at 1435 mm gauge
        sl = np.stack([lateral(rs, -half, z_top - 0.17), lateral(rs, half, z_top - 0.17)],
                      axis=1).reshape(-1, 3)

        def lines(p, color, thick):
            return LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=thick,
                                 points=[Point3(x=float(a), y=float(b), z=float(c))
                                         for a, b, c in p], color=color)
        ent = SceneEntity(timestamp=stamp(t_ns), frame_id=WORLD, id="track",
                          lines=[lines(sl, _color(0.45, 0.35, 0.25), 0.12),
                                 lines(rails, _color(0.25, 0.25, 0.28), 0.07),
                                 lines(centre, _color(0.6, 0.6, 0.9, 0.5), 0.01)])
        return SceneUpdate(entities=[ent])

    def bodies_update(self, d: np.ndarray, t_ns: int, poses=None) -> SceneUpdate:
        """poses: ``poses(d)`` if the caller has them already."""
        ts = stamp(t_ns)
        ents = []
        poses = self.poses(d) if poses is None else poses
        for b, (p, q) in enumerate(poses):
            kind = self.bodies[b, F.B_KIND]
            name = self.names[b]
            if kind in (F.B_KIND_CARBODY, F.B_KIND_BOGIE, F.B_KIND_FRAME):
                lx, wy, hz = self.size[b]
                col = {F.B_KIND_CARBODY: _color(0.8, 0.8, 0.85, 0.35),
                       F.B_KIND_BOGIE: _color(0.15, 0.3, 0.6, 0.9),
                       F.B_KIND_FRAME: _color(0.5, 0.5, 0.5, 0.25)}[kind]
                ents.append(SceneEntity(timestamp=ts, frame_id=WORLD, id=name, cubes=[
                    CubePrimitive(pose=_pose(p, q), size=Vector3(x=lx, y=wy, z=hz),
                                  color=col)]))
            elif kind == F.B_KIND_WHEELSET:
                ents.append(self._wheelset(ts, name, p, q))
        ents += self._contacts(d, ts, poses)
        return SceneUpdate(entities=ents)

    def _wheelset(self, ts, name, p, q) -> SceneEntity:
        lk = self.look
        tilt = _qmul(q, _axis(0, math.pi / 2))  # cylinders along the axle (y)
        steel = _color(0.55, 0.55, 0.6)
        cyl = []
        for side in (1.0, -1.0):
            c = p + _rotate(q, np.array([0.0, side * self.b, 0.0]))
            cyl.append(CylinderPrimitive(pose=_pose(c, tilt), size=Vector3(
                x=2 * self.r0, y=2 * self.r0, z=lk.wheel_width_m), bottom_scale=1.0,
                top_scale=1.0, color=steel))
        cyl.append(CylinderPrimitive(pose=_pose(p, tilt), size=Vector3(
            x=0.16, y=0.16, z=2 * self.b), bottom_scale=1.0, top_scale=1.0, color=steel))
        return SceneEntity(timestamp=ts, frame_id=WORLD, id=name, cylinders=cyl)

    def _contacts(self, d, ts, poses) -> list[SceneEntity]:
        """Per wheel: its patches as spheres, Q and Y arrows at the most loaded patch."""
        lk = self.look
        ents = []
        for w in range(self.n_wheels):
            side = 1.0 if w % 2 == 0 else -1.0  # left wheels first: field side +y
            p, q = poses[int(self.ws[w // 2, F.W_BODY])]
            n = int(d[self.at["npatch"] + w])
            out = self.at["out_wheel"] + w * F.N_WHEEL_OUT
            qf, yf = float(d[out + F.WO_Q]), float(d[out + F.WO_Y])
            spheres, use, best, pts = [], 0.0, -1.0, None
            for k in range(min(n, F.MAX_PATCHES)):
                pa = self.at["patches"] + (w * F.MAX_PATCHES + k) * F.N_PATCH
                fo = self.at["forces"] + (w * F.MAX_PATCHES + k) * F.N_FORCE
                fn, mu = float(d[fo + F.C_FN]), float(d[fo + F.C_MU])
                if not fn > 0:
                    continue
                t = math.hypot(float(d[fo + F.C_FX]), float(d[fo + F.C_FY]))
                u = t / (mu * fn) if mu > 0 else 0.0
                # the patch on the wheelset's own axes: lateral from the rail-profile
                # origin, height of the rail surface, below the axle by the radius
                rel = np.array([float(d[pa + F.P_X]),
                                side * (self.y_rail + float(d[pa + F.P_Y_RAIL])),
                                -float(d[pa + F.P_RADIUS])])
                c = p + _rotate(q, rel)
                spheres.append(SpherePrimitive(pose=_pose(c, (1.0, 0.0, 0.0, 0.0)),
                                               size=Vector3(x=0.05, y=0.05, z=0.05),
                                               color=use_color(u)))
                use = max(use, u)
                if fn > best:
                    best, pts = fn, c
            arrows = []
            if pts is not None:
                col = use_color(use)
                up = _rotate(q, np.array([0.0, 0.0, 1.0]))
                lat = _rotate(q, np.array([0.0, side * (1.0 if yf >= 0 else -1.0), 0.0]))
                for direction, f in ((up, qf), (lat, abs(yf))):
                    length = f * lk.force_m_per_n
                    if length > 0.01:
                        arrows.append(ArrowPrimitive(
                            pose=_pose(pts, _toward(direction)), shaft_length=0.8 * length,
                            shaft_diameter=0.04, head_length=0.2 * length, head_diameter=0.1,
                            color=col))
            ents.append(SceneEntity(timestamp=ts, frame_id=WORLD, id=f"contact.{w}",
                                    spheres=spheres, arrows=arrows))
        return ents
