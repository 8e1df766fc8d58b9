"""The closed loop on a plant nobody here wrote: MuJoCo.

``Testbed(scenario)`` builds a MuJoCo world from a scenario — the robot (the
packaged ``models/wmr_paper.xml``, or your own MJCF), a floor, the terrain
patches as low-friction tiles and the obstacles as cylinders — and
``Testbed.run(filter, seed)`` drives it with the scenario's ``SlipFilter``,
``Reference`` and ``Controller`` at the scenario's control period, with the
physics at 1 kHz (or finer). Slip is not drawn from a profile here: it is
whatever the contact physics makes of the wheels' torque, and its truth is
measured from the hub velocities with the paper's definitions:

- ``i = (r ω − v_hub) / (r ω)`` per wheel, ``v_hub`` the wheel centre's
  velocity along the chassis heading;
- ``δ = −v_lat / v`` at the axle midpoint (eq 9's lateral velocity is
  ``−δ v``).

Every setting, and why, is in ``docs/physics.md``. Needs ``mujoco`` (``pip
install mujoco==4.0.1``).
"""

import json
import math
import os

import numpy as np

from . import _native
from ._native import Controller, Reference, SlipFilter, WmrError

#: The packaged robot: the paper's r = 0.125 m, b = 0.5 m.
ROBOT = os.path.join(os.path.dirname(__file__), "models", "wmr_paper.xml")

#: χ²(0.95) upper bounds by degrees of freedom (1–6), for the NEES and NIS.
CHI2_95 = (3.841458820694124, 5.991464547107979, 7.814727903251178,
           9.487729036781154, 11.070497693516351, 12.591587243743977)

#: The three controllers, as the scenario fields that select them.
LAWS = {
    "repaired": {},
    "printed": {"controller.law": "printed", "controller.k1": 50.0, "controller.k2": 20.0,
                "controller.theta_rate": "backward_difference"},
    "kanayama": {"controller.law": "kanayama"},
}

#: The packaged robot's drive as the controller's `[actuator]` (R29,
#: docs/physics.md): a velocity servo kv = 5 N·m·s/rad with ±10 N·m on a
#: wheel that moves J ≈ 0.215 kg·m² (armature 0.05, the tyre 0.0094 and
#: half the 20 kg robot at r = 0.125 m: 0.156), so τ = J/kv ≈ 0.043 s and
#: a_max = 10/J ≈ 46.5 rad/s².
MOTORS = {"time_constant": 0.043, "accel_limit": 46.5}

#: The same motors where the grip, not the torque, limits braking: μ = 0.2
#: (the slip-rich tiles) allows μ g / r ≈ 15.7 rad/s² of wheel-speed change.
MOTORS_ON_ICE = {"time_constant": 0.043, "accel_limit": 15.7}

#: The library's slip model for a physical robot (docs/reproduction.md R27):
#: Gauss–Markov slip driven by wheel travel and the guarded AUKF, as the
#: ``set`` fields of the library's defaults. ``Testbed.run`` uses it unless
#: ``slip_model="scenario"`` (the paper's scenarios name the paper's
#: per-step random walk and an unguarded AUKF).
LIBRARY_SLIP = json.loads(_native.library_slip_fields())

#: The slip-blind UKF: the slip states frozen at zero.
SLIP_BLIND = {"estimator.p0[3]": 1e-12, "estimator.p0[4]": 1e-12, "estimator.p0[5]": 1e-12,
              "estimator.q[3]": 0.0, "estimator.q[4]": 0.0, "estimator.q[5]": 0.0,
              "estimator.initial_slip": {"i_l": 0.0, "i_r": 0.0, "delta": 0.0}}

#: Below this wheel speed r·ω (m/s), or this body speed for δ, the slip's
#: truth is NaN: the ratios are 0/0 at rest, and near it a millimetre per
#: second of creep reads as a slip of order one.
SLIP_SPEED_MIN = 0.25


def _mujoco():
    try:
        import mujoco
    except ImportError as e:  # pragma: no cover - the message is the point
        raise WmrError("wmr.physics needs MuJoCo: pip install mujoco==4.0.1") from e
    return mujoco


def _yaw(quat):
    w, x, y, z = quat
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Testbed:
    """A scenario's world in MuJoCo with the robot of ``robot`` (an MJCF
    path; default the packaged paper robot).

    - ``wheels``, ``motors``, ``chassis``: the names of the wheel hinge
      joints (left, right), their velocity actuators and the chassis body
      (whose origin is the pose the filter estimates: the axle midpoint).
    - ``floor_mu``, ``patch_mu``: sliding friction of the floor and of every
      terrain patch of the scenario (the patches' slip profiles are for the
      kinematic plant; here a patch is a tile of lower friction).
    - ``floor_size``: half the side of the square floor (m), centred on the
      origin; obstacles and patches must lie on it.
    - ``timestep``: the physics step (s); it must divide the scenario's
      control period.
    - ``encoder_ticks``: ticks per wheel revolution (None: exact angles).
    - ``set``: scenario fields by dotted path, as everywhere in ``wmr``.
    """

    def __init__(self, scenario="paper-line", set=None, robot=None,
                 wheels=("left_wheel", "right_wheel"), motors=("left_motor", "right_motor"),
                 chassis="chassis", floor_mu=1.0, patch_mu=0.2, floor_size=60.0,
                 timestep=0.001, encoder_ticks=None):
        self.mujoco = _mujoco()
        self.scenario_spec, self.set = scenario, dict(set or {})
        self.sc = json.loads(_native.scenario_json(scenario, self.set))
        self.robot_path = ROBOT if robot is None else os.fspath(robot)
        self.wheel_names, self.motor_names, self.chassis_name = wheels, motors, chassis
        self.floor_mu, self.patch_mu, self.floor_size = floor_mu, patch_mu, floor_size
        self.encoder_ticks = encoder_ticks
        ts = self.sc["ts"]
        self.substeps = round(ts / timestep)
        if timestep <= 0 or self.substeps < 1 or abs(self.substeps * timestep - ts) > 1e-9 * ts:
            raise WmrError(f"timestep {timestep} s does not divide the control period {ts} s")
        self.timestep = timestep
        self.model = self._build()
        self._names()

    # --- the world ---------------------------------------------------------

    def _build(self):
        mj = self.mujoco
        if not os.path.isfile(self.robot_path):
            raise WmrError(f"robot MJCF `{self.robot_path}`: no such file")
        try:
            spec = mj.MjSpec.from_file(self.robot_path)
        except Exception as e:
            raise WmrError(f"robot MJCF `{self.robot_path}` does not parse: {e}") from e
        spec.option.timestep = self.timestep
        self._floor(spec)
        self._patches(spec)
        self._obstacles(spec)
        try:
            return spec.compile()
        except Exception as e:
            raise WmrError(f"robot MJCF `{self.robot_path}` does not compile: {e}") from e

    def _on_floor(self, what, x, y, radius):
        h = self.floor_size
        if abs(x) + radius > h or abs(y) + radius > h:
            raise WmrError(f"{what} at ({x}, {y}) reaches outside the floor "
                           f"(a square of half-side {h} m about the origin)")

    def _floor(self, spec):
        mj = self.mujoco
        g = spec.worldbody.add_geom()
        g.name, g.type = "floor", mj.mjtGeom.mjGEOM_PLANE
        g.size = [self.floor_size, self.floor_size, 0.1]
        g.friction = [self.floor_mu, 0.005, 0.0001]
        g.priority = 1  # the floor's friction, not the larger of it and the tyre's
        g.rgba = [0.85, 0.85, 0.8, 1.0]

    def _patches(self, spec):
        mj = self.mujoco
        for i, p in enumerate(self.sc["terrain"]):
            shape = p["shape"]
            g = spec.worldbody.add_geom()
            g.name = f"patch{i}"
            # 2 mm proud of the floor, so a wheel on it touches it alone;
            # priority 1, so its friction wins over the tyre's (MuJoCo
            # otherwise takes the larger of the two).
            if shape["kind"] == "circle":
                self._on_floor(f"terrain[{i}]", shape["x"], shape["y"], shape["radius"])
                g.type = mj.mjtGeom.mjGEOM_CYLINDER
                g.size = [shape["radius"], 0.001, 0.0]
                g.pos = [shape["x"], shape["y"], 0.001]
            else:
                pts = np.array(shape["points"], dtype=float)
                lo, hi = pts.min(axis=0), pts.max(axis=0)
                rect = all(any(abs(q[j] - b[j]) < 1e-12 for b in (lo, hi)) for q in pts for j in (0, 1))
                if len(pts) != 4 or not rect:
                    raise WmrError(f"terrain[{i}]: only circles and axis-aligned rectangles "
                                   "become MuJoCo tiles")
                c, half = (lo + hi) / 2.0, (hi - lo) / 2.0
                self._on_floor(f"terrain[{i}]", c[0], c[1], float(np.hypot(*half)))
                g.type = mj.mjtGeom.mjGEOM_BOX
                g.size = [half[0], half[1], 0.001]
                g.pos = [c[0], c[1], 0.001]
            g.friction = [self.patch_mu, 0.005, 0.0001]
            g.priority = 1
            g.rgba = [0.85, 0.7, 0.4, 1.0]

    def _obstacles(self, spec):
        mj = self.mujoco
        for i, o in enumerate(self.sc["obstacles"]):
            if o["alpha_c"] != o["beta_c"]:
                raise WmrError(f"obstacles[{i}]: only circular obstacles (alpha_c = beta_c) "
                               "become MuJoCo cylinders")
            radius = o["l"] * o["alpha_c"]
            self._on_floor(f"obstacles[{i}]", o["x"], o["y"], radius)
            g = spec.worldbody.add_geom()
            g.name, g.type = f"obstacle{i}", mj.mjtGeom.mjGEOM_CYLINDER
            # The body of the obstacle: its avoidance region (d < l) less
            # the robot's half-width, so touching it means d < l.
            g.size = [max(radius - 0.3, 0.05), 0.5, 0.0]
            g.pos = [o["x"], o["y"], 0.5]
            g.rgba = [0.8, 0.25, 0.2, 1.0]

    def _names(self):
        mj, m = self.mujoco, self.model

        def find(kind, name, what):
            i = mj.mj_name2id(m, kind, name)
            if i < 0:
                raise WmrError(f"robot MJCF `{self.robot_path}` has no {what} `{name}`")
            return i

        joints = [find(mj.mjtObj.mjOBJ_JOINT, n, "joint") for n in self.wheel_names]
        for n, j in zip(self.wheel_names, joints):
            if m.jnt_type[j] != mj.mjtJoint.mjJNT_HINGE:
                raise WmrError(f"robot MJCF joint `{n}` is not a hinge")
        self.qadr = [int(m.jnt_qposadr[j]) for j in joints]
        self.dadr = [int(m.jnt_dofadr[j]) for j in joints]
        self.wheel_bodies = [int(m.jnt_bodyid[j]) for j in joints]
        self.actuators = [find(mj.mjtObj.mjOBJ_ACTUATOR, n, "actuator") for n in self.motor_names]
        self.chassis = find(mj.mjtObj.mjOBJ_BODY, self.chassis_name, "body")
        root = [j for j in range(m.njnt)
                if m.jnt_type[j] == mj.mjtJoint.mjJNT_FREE and m.jnt_bodyid[j] == self.chassis]
        if not root:
            raise WmrError(f"robot MJCF body `{self.chassis_name}` has no free joint")
        self.root_q = int(m.jnt_qposadr[root[0]])
        self.r, self.b = self.sc["robot"]["r"], self.sc["robot"]["b"]
        self.force_limit = [float(max(abs(m.actuator_forcerange[a][0]), abs(m.actuator_forcerange[a][1])))
                            if m.actuator_forcelimited[a] else math.inf for a in self.actuators]

    # --- one run -----------------------------------------------------------

    def _start(self, data):
        """The scenario's initial pose, settled on its wheels at rest."""
        mj, sc = self.mujoco, self.sc
        x0, y0, th0 = sc["initial"]["x"], sc["initial"]["y"], sc["initial"]["theta"]
        q = self.root_q
        data.qpos[q:q + 3] = [x0, y0, float(self.model.body_pos[self.chassis][2])]
        data.qpos[q + 3:q + 7] = [math.cos(th0 / 2.0), 0.0, 0.0, math.sin(th0 / 2.0)]
        mj.mj_forward(self.model, data)
        for _ in range(200):  # 0.2 s to settle into the contact
            mj.mj_step(self.model, data)
        data.qvel[:] = 0.0
        data.time = 0.0
        mj.mj_forward(self.model, data)

    def _pose(self, data):
        q = self.root_q
        return (float(data.qpos[q]), float(data.qpos[q + 1]), _yaw(data.qpos[q + 3:q + 7]))

    def _twist(self, data, body):
        """The body's world-frame ``[angular, linear]`` velocity at its frame origin
        (``mjOBJ_XBODY``: ``mjOBJ_BODY`` would give it at the centre of mass)."""
        res = np.zeros(6)
        self.mujoco.mj_objectVelocity(self.model, data, self.mujoco.mjtObj.mjOBJ_XBODY, body, res, 0)
        return res

    def _velocity(self, data, body):
        """The body's world-frame linear velocity at its origin."""
        return self._twist(data, body)[3:]

    def slip(self, data):
        """The physics' slip now: ``(i_l, i_r, δ)`` from the hub velocities
        (NaN where a speed is below ``SLIP_SPEED_MIN``)."""
        th = self._pose(data)[2]
        fwd, left = np.array([math.cos(th), math.sin(th), 0.0]), np.array([-math.sin(th), math.cos(th), 0.0])
        out = []
        for body, d in zip(self.wheel_bodies, self.dadr):
            rw = self.r * float(data.qvel[d])
            v_hub = float(self._velocity(data, body) @ fwd)
            out.append((rw - v_hub) / rw if abs(rw) >= SLIP_SPEED_MIN else math.nan)
        vel = self._velocity(data, self.chassis)
        v, v_lat = float(vel @ fwd), float(vel @ left)
        out.append(-v_lat / v if abs(v) >= SLIP_SPEED_MIN else math.nan)
        return tuple(out)

    def _encoders(self, data):
        q = np.array([data.qpos[a] for a in self.qadr])
        if self.encoder_ticks:
            step = 2.0 * math.pi / self.encoder_ticks
            q = np.floor(q / step) * step
        return q

    def run(self, filter="aukf", seed=0, law="repaired", slip_blind=False, duration=None,
            slip_model="library", drive=None):
        """One closed loop: the scenario's filter (``"ukf"``, ``"aukf"``, any
        scheme; ``slip_blind`` freezes its slip at zero) with the library's
        slip model (``slip_model="library"``, ``LIBRARY_SLIP``) or the
        scenario's own (``"scenario"``), ``law`` (one of ``LAWS``) and sensor
        noise seeded by ``seed``, for the scenario's duration (or
        ``duration`` s). ``drive`` (``MOTORS``, ``MOTORS_ON_ICE`` or a dict
        with ``time_constant`` and ``accel_limit``) is the drive the
        controller and its reference know: the safety filter, the gain
        schedule and the reference's clock use it (R29); default: the
        scenario's. Returns numpy columns, one row per control tick (see
        ``docs/physics.md``)."""
        if law not in LAWS:
            raise WmrError(f"law `{law}`: one of {', '.join(LAWS)}")
        if slip_model not in ("library", "scenario"):
            raise WmrError(f"slip_model `{slip_model}`: \"library\" or \"scenario\"")
        model = LIBRARY_SLIP if slip_model == "library" else {}
        fields = {**model, **self.set, **LAWS[law], **(SLIP_BLIND if slip_blind else {})}
        knows = dict(fields)
        if drive is not None:
            if set(drive) != {"time_constant", "accel_limit"}:
                raise WmrError("drive: a dict with `time_constant` and `accel_limit`")
            knows.update({f"actuator.{k}": float(v) for k, v in drive.items()})
        loop = _Loop(self, filter, (fields, knows), seed)
        steps = int(round((self.sc["duration"] if duration is None else duration) / self.sc["ts"]))
        if steps < 1 or steps > 10_000_000:
            raise WmrError(f"duration: {steps} control steps (1 to 10 000 000)")
        for k in range(steps):
            loop.tick(k)
        return loop.columns()


class _Sensors:
    """The scenario's sensors on the MuJoCo state: pose (and velocity) every
    tick for the single-sensor kinds, or the camera streams at their rates
    and latencies (a late reading is fused on arrival, as a robot without
    latency compensation would)."""

    def __init__(self, sc, seed):
        self.rng = np.random.default_rng(seed)
        s = sc["sensors"]
        self.ts = sc["ts"]
        self.streams = []
        if s["kind"] == "multi_rate":
            for i, st in enumerate(s["stream"]):
                ch = {"camera_pose": "pose", "camera_heading": "heading",
                      "velocity": "velocity"}.get(st["kind"])
                if ch is None:
                    raise WmrError(f"sensors.stream[{i}].kind `{st['kind']}`: the MuJoCo testbed "
                                   "has camera_pose, camera_heading and velocity streams")
                period = None if st.get("rate") is None else 1.0 / st["rate"]
                delay = int(round(st.get("latency", 0.0) / self.ts))
                self.streams.append((ch, np.array(st["std"]), period, delay))
        else:
            kinds = {"pose": ("pose",), "velocity": ("velocity",),
                     "pose_velocity": ("pose", "velocity")}[s["kind"]]
            for ch in kinds:
                std = s["pose_std"] if ch == "pose" else s["velocity_std"]
                self.streams.append((ch, np.array(std), None, 0))
        self.channels = sorted({c for c, *_ in self.streams},
                               key=("pose", "odometry", "heading", "velocity").index)
        self.next = [0.0] * len(self.streams)
        self.flight = []  # (due step, channel, z)

    def read(self, k, pose, rate):
        t = k * self.ts
        exact = {"pose": pose, "heading": (pose[2],), "velocity": rate}
        for i, (ch, std, period, delay) in enumerate(self.streams):
            if period is not None:
                if t + 1e-9 < self.next[i]:
                    continue
                self.next[i] += period
            z = np.array(exact[ch], dtype=float) + std * self.rng.standard_normal(len(std))
            if ch in ("pose", "heading"):
                z[-1] = _wrap(z[-1])
            self.flight.append((k + delay, ch, list(z)))
        now = {}
        for due, ch, z in [f for f in self.flight if f[0] <= k]:
            now[ch] = z
        self.flight = [f for f in self.flight if f[0] > k]
        return now


class _Loop:
    """One MuJoCo closed loop and its record."""

    def __init__(self, bed, filter, fields, seed):
        self.bed, self.mj = bed, bed.mujoco
        spec = bed.scenario_spec
        fields, knows = fields
        self.sensors = _Sensors(bed.sc, seed)
        self.filter = SlipFilter(spec, filter, channels=self.sensors.channels, set=fields)
        self.reference = Reference(spec, set=knows)
        self.controller = Controller(spec, set=knows)
        self.data = self.mj.MjData(bed.model)
        bed._start(self.data)
        self.q_prev = bed._encoders(self.data)
        self.obstacles = [(o["x"], o["y"], o["l"]) for o in bed.sc["obstacles"]]
        self.rows = {k: [] for k in COLUMNS}

    def tick(self, k):
        bed, d = self.bed, self.data
        ts = bed.sc["ts"]
        t = k * ts
        pose = bed._pose(d)
        tw = bed._twist(d, bed.chassis)
        rate = (float(tw[3]), float(tw[4]), float(tw[2]))
        q = bed._encoders(d)
        enc = (q - self.q_prev) / ts if k > 0 else (None, None)
        self.q_prev = q
        readings = self.sensors.read(k, pose, rate)
        est = self.filter.step(t, enc[0], enc[1], **readings)
        x = est["x"]
        r = self.reference.at(t, x)
        c = self.controller.step(x, r, var=[float(v) for v in np.diag(est["P"])])
        d.ctrl[bed.actuators[0]], d.ctrl[bed.actuators[1]] = c["omega_l"], c["omega_r"]
        self._record(k, t, pose, est, r, c, readings)
        self.mj.mj_step(bed.model, d, nstep=bed.substeps)
        # MuJoCo resets the state and counts a warning when an acceleration
        # is not finite (mj_checkAcc), so a blow-up shows there, or as NaN.
        w = self.mj.mjtWarning
        bad = sum(int(d.warning[i].number) for i in (w.mjWARN_BADQACC, w.mjWARN_BADQVEL,
                                                     w.mjWARN_BADQPOS))
        if bad or not np.isfinite(d.qpos).all():
            raise WmrError("the MuJoCo simulation went unstable (NaN in qpos, qvel or qacc) "
                           f"between t = {t:.3f} s and {t + ts:.3f} s")

    def _record(self, k, t, pose, est, r, c, readings):
        bed, d, rows = self.bed, self.data, self.rows
        x, P = est["x"], est["P"]
        e = np.array([x[0] - pose[0], x[1] - pose[1], _wrap(x[2] - pose[2])])
        nees = float(e @ np.linalg.solve(P[:3, :3], e))
        i_l, i_r, delta = bed.slip(d)
        dist = min((math.hypot(pose[0] - ox, pose[1] - oy) - l for ox, oy, l in self.obstacles),
                   default=math.inf)
        torque = [float(d.actuator_force[a]) for a in bed.actuators]
        sat = any(abs(tq) >= 0.999 * lim for tq, lim in zip(torque, bed.force_limit))
        vals = {
            "t": t, "x": pose[0], "y": pose[1], "theta": pose[2],
            "est_x": x[0], "est_y": x[1], "est_theta": x[2],
            "est_i_r": x[3], "est_i_l": x[4], "est_delta": x[5],
            "sd_i_r": math.sqrt(max(P[3, 3], 0.0)), "sd_i_l": math.sqrt(max(P[4, 4], 0.0)),
            "sd_delta": math.sqrt(max(P[5, 5], 0.0)),
            "i_l": i_l, "i_r": i_r, "delta": delta,
            "ref_x": r["x"], "ref_y": r["y"],
            "e": math.hypot(pose[0] - r["x"], pose[1] - r["y"]),
            "pose_err": math.hypot(e[0], e[1]), "nees": nees,
            "nis": est["nis"], "nis_dim": est["nis_dim"],
            "cmd_omega_l": c["omega_l"], "cmd_omega_r": c["omega_r"],
            "omega_l": float(d.qvel[bed.dadr[0]]), "omega_r": float(d.qvel[bed.dadr[1]]),
            "torque_l": torque[0], "torque_r": torque[1], "torque_saturated": sat,
            "saturated": bool(c.get("saturated", False)), "estimate_in_region": c["collision"],
            "clearance": dist, "on_patch": self._on_patch(pose),
        }
        for key, v in vals.items():
            rows[key].append(v)

    def _on_patch(self, pose):
        for p in self.bed.sc["terrain"]:
            s = p["shape"]
            if s["kind"] == "circle" and math.hypot(pose[0] - s["x"], pose[1] - s["y"]) <= s["radius"]:
                return True
            if s["kind"] == "polygon":
                pts = np.array(s["points"])
                lo, hi = pts.min(axis=0), pts.max(axis=0)
                if lo[0] <= pose[0] <= hi[0] and lo[1] <= pose[1] <= hi[1]:
                    return True
        return False

    def columns(self):
        return {k: np.array(v) for k, v in self.rows.items()}


#: The columns of ``Testbed.run``.
COLUMNS = ("t", "x", "y", "theta", "est_x", "est_y", "est_theta", "est_i_r", "est_i_l",
           "est_delta", "sd_i_r", "sd_i_l", "sd_delta", "i_l", "i_r", "delta", "ref_x",
           "ref_y", "e", "pose_err", "nees", "nis", "nis_dim", "cmd_omega_l", "cmd_omega_r",
           "omega_l", "omega_r", "torque_l", "torque_r", "torque_saturated", "saturated",
           "estimate_in_region", "clearance", "on_patch")


def summary(run, last=2.0):
    """One run's verdict numbers: collisions and the minimum clearance
    (d − l, m), the final and last-``last``-s tracking error (m), the pose
    error of the estimate (m), the slip-estimation RMSE against the physics
    truth (over the steps where it is defined) and the truth's own RMS
    (``slip_rms``: i_L, i_R and δ pooled), and the fraction of steps whose
    pose NEES (χ²₃) and NIS (χ²ₘ) lie inside their 95 % bounds."""
    t = run["t"]
    tail = t >= t[-1] - last + 1e-9
    out = {
        "collided": bool((run["clearance"] < 0.0).any()),
        "min_clearance": float(run["clearance"].min()),
        "final_error": float(run["e"][-1]),
        "last_error": float(run["e"][tail].mean()),
        "pose_rmse": float(np.sqrt(np.mean(run["pose_err"] ** 2))),
        "nees_in": float(np.mean(run["nees"] <= CHI2_95[2])),
        "torque_saturated": float(np.mean(run["torque_saturated"])),
        "command_saturated": float(np.mean(run["saturated"])),
        "smoothness": float(np.mean(np.abs(np.diff(run["cmd_omega_l"])) +
                                    np.abs(np.diff(run["cmd_omega_r"]))) / 2.0),
    }
    dims = run["nis_dim"].astype(int)
    has = dims > 0
    bound = np.array([CHI2_95[m - 1] if m > 0 else np.inf for m in dims])
    out["nis_in"] = float(np.mean(run["nis"][has] <= bound[has])) if has.any() else math.nan
    truth = np.concatenate([run[k][np.isfinite(run[k])] for k in ("i_l", "i_r", "delta")])
    out["slip_rms"] = float(np.sqrt(np.mean(truth ** 2))) if truth.size else math.nan
    for name, est in (("i_l", "est_i_l"), ("i_r", "est_i_r"), ("delta", "est_delta")):
        ok = np.isfinite(run[name])
        err = run[est][ok] - run[name][ok]
        out[f"{name}_rmse"] = float(np.sqrt(np.mean(err ** 2))) if ok.any() else math.nan
    return out
