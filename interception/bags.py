"""ROS 2 bags in and out, without ROS installed (``rosbags``, pure Python).

``interception simulate --bag OUT`` writes an episode as a rosbag2 (MCAP
storage) with standard message types and REP 103/105 frames (``odom`` the
fixed frame, where the robot started; ``base_link`` the robot, x forward, y
left):

============================  =================================  ==============================================
topic                         type                               what
============================  =================================  ==============================================
``/cmd_vel``                  ``geometry_msgs/msg/Twist``        the command of each control step
``/odom``                     ``nav_msgs/msg/Odometry``          the robot's pose in ``odom`` and its velocity
                                                                 over the last control period, in ``base_link``
``/tf``                       ``tf2_msgs/msg/TFMessage``         ``odom`` -> ``base_link``
``/person/detection``         ``geometry_msgs/msg/PointStamped`` each detection the filter was given, in
                                                                 ``base_link``, stamped with its frame's time:
                                                                 the camera's rate, misses absent, false
                                                                 detections included
``/person/estimate``          ``nav_msgs/msg/Odometry``          the filter's estimate in ``base_link``
                                                                 (child frame ``person``): position and velocity
                                                                 with their covariances
``/interception/goal``        ``geometry_msgs/msg/PoseStamped``  the predicted goal in ``base_link``, oriented
                                                                 along the desired heading
============================  =================================  ==============================================

``interception replay BAG`` reads the detections and the odometry (topic names
configurable), runs the filter and the controller offline, one step per
odometry message, and returns the commands they would have sent, beside the
bag's ``/cmd_vel`` when it has one. The step is the C library's
(:class:`~interception.export.c.Step`): each odometry message's twist is the
robot's velocity over the period before it, and the latest detection stamped
within that period is the step's detection (detections are applied when
their frame was taken, so a bag of a robot whose detector lags replays as if
it did not). A replayed simulated episode gives the simulation's commands to
1e-9.
"""

import math
import pathlib
from typing import NamedTuple

import numpy as np


#: The topics written and, by default, read.
TOPICS = {"cmd_vel": "/cmd_vel", "odom": "/odom", "tf": "/tf", "detection": "/person/detection",
          "estimate": "/person/estimate", "goal": "/interception/goal"}
TYPES = {"cmd_vel": "geometry_msgs/msg/Twist", "odom": "nav_msgs/msg/Odometry", "tf": "tf2_msgs/msg/TFMessage",
         "detection": "geometry_msgs/msg/PointStamped", "estimate": "nav_msgs/msg/Odometry",
         "goal": "geometry_msgs/msg/PoseStamped"}
ODOM, BASE, PERSON = "odom", "base_link", "person"
#: The odometry's period may differ from the controller's T by this fraction.
PERIOD_TOLERANCE = 0.25
#: Variance written for the components the estimate does not have (z, rotations).
UNKNOWN = 1e6


def _rosbags():
    try:
        from rosbags.rosbag2 import Reader, StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ValueError("bags need the rosbags package; install it with: pip install 'interception[bags]'") \
            from None
    return Reader, Writer, StoragePlugin, get_typestore(Stores.ROS2_HUMBLE)


def _ns(t):
    return int(round(t * 1e9))


# ---------------------------------------------------------------- writing
def check_new(path):
    """A ValueError unless ``path`` is free for a new bag (rosbags creates the folder)."""
    path = pathlib.Path(path)
    if path.exists():
        raise ValueError(f"--bag: {str(path)!r} exists; the bag is written to a new folder")
    if not path.parent.exists():
        raise ValueError(f"--bag: the folder {str(path.parent)!r} does not exist")
    return path


def write(path, recording):
    """Write a :class:`~interception.export.record.Recording` (an episode with
    the camera + EKF) as a rosbag2 folder ``path``, MCAP storage."""
    path = check_new(path)
    Reader, Writer, StoragePlugin, ts = _rosbags()
    T = ts.types
    episode, detections, covariances = recording
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Vector3, Point, Quaternion = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Point"], \
        T["geometry_msgs/msg/Quaternion"]
    Pose, Twist = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/Twist"]

    def header(t, frame):
        ns = _ns(t)
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame)

    def yaw(angle):
        return Quaternion(x=0.0, y=0.0, z=math.sin(angle / 2), w=math.cos(angle / 2))

    def twist(v, omega, vy=0.0):
        return Twist(linear=Vector3(x=float(v), y=float(vy), z=0.0), angular=Vector3(x=0.0, y=0.0, z=float(omega)))

    def covariance6(block):
        """A 6x6 row-major covariance (x, y, z, rotations) with the 2x2 ``block`` for x, y."""
        c = np.diag([0.0, 0.0, UNKNOWN, UNKNOWN, UNKNOWN, UNKNOWN])
        c[:2, :2] = block
        return c.ravel()

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = {k: writer.add_connection(TOPICS[k], TYPES[k], typestore=ts) for k in TOPICS}

        def put(key, t, message):
            writer.write(conn[key], _ns(t), ts.serialize_cdr(message, TYPES[key]))

        applied = (0.0, 0.0)
        for k, t in enumerate(episode.t):
            x, y, theta = (float(a) for a in episode.pose[k])
            pose = Pose(position=Point(x=x, y=y, z=0.0), orientation=yaw(theta))
            for d in detections[k]:
                point = Point(x=d.depth * math.cos(d.bearing), y=d.depth * math.sin(d.bearing), z=0.0)
                put("detection", d.t, T["geometry_msgs/msg/PointStamped"](header=header(d.t, BASE), point=point))
            odom = T["nav_msgs/msg/Odometry"](
                header=header(t, ODOM), child_frame_id=BASE,
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist(*applied), covariance=np.zeros(36)))
            put("odom", t, odom)
            transform = T["geometry_msgs/msg/Transform"](translation=Vector3(x=x, y=y, z=0.0), rotation=yaw(theta))
            put("tf", t, T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
                header=header(t, ODOM), child_frame_id=BASE, transform=transform)]))
            xi1, xi2, vtx, vty = (float(a) for a in episode.estimate[k])
            P = covariances[k]  # state order [vtx_R, vty_R, xi1, xi2]
            estimate = T["nav_msgs/msg/Odometry"](
                header=header(t, BASE), child_frame_id=PERSON,
                pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=Pose(position=Point(x=xi1, y=xi2, z=0.0), orientation=yaw(math.atan2(vty, vtx))),
                    covariance=covariance6(P[2:, 2:])),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist(vtx, 0.0, vty),
                                                                 covariance=covariance6(P[:2, :2])))
            put("estimate", t, estimate)
            e, alpha, _, sigma = (float(a) for a in episode.errors[k])
            goal = Pose(position=Point(x=e * math.cos(alpha), y=e * math.sin(alpha), z=0.0), orientation=yaw(sigma))
            put("goal", t, T["geometry_msgs/msg/PoseStamped"](header=header(t, BASE), pose=goal))
            v, omega = (float(a) for a in episode.command[k])
            put("cmd_vel", t, twist(v, omega))
            applied = (v, omega)
    return path


# ---------------------------------------------------------------- reading
class Replay(NamedTuple):
    """What :func:`replay` computed, one row per odometry message."""

    t: np.ndarray  #: the odometry's stamps, s
    command: np.ndarray  #: (v, omega) the controller would have sent
    mode: np.ndarray  #: its modes (``policy.MODES``)
    estimate: np.ndarray  #: the filter's (xi1, xi2, vtx_R, vty_R)
    recorded: np.ndarray | None  #: the bag's last /cmd_vel at or before each step (None: no such topic)
    detections: int  #: detections used
    skipped: int  #: detections not used (more than one within a control period)

    def summary(self):
        """The replay's figures (JSON-serialisable)."""
        out = {"steps": len(self.t), "duration_s": float(self.t[-1] - self.t[0]) if len(self.t) else 0.0,
               "detections_used": self.detections, "detections_skipped": self.skipped,
               "stopped": bool((self.mode == "stop").any())}
        if self.recorded is not None:
            out["max_difference_from_recorded"] = float(np.abs(self.command - self.recorded).max())
        return out


def _stamp(message):
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def _increasing(topic, stamps):
    stamps = np.asarray(stamps, dtype=np.int64)
    bad = np.flatnonzero(np.diff(stamps) <= 0) if topic != "detection" else np.flatnonzero(np.diff(stamps) < 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(f"{topic}: stamps are not in increasing order at message {i} "
                         f"({stamps[i] * 1e-9:.9g} s after {stamps[i - 1] * 1e-9:.9g} s)")
    return stamps


def read(path, topics=None, base_frame=BASE):
    """The detections, odometry and commands of a bag, checked.

    Returns a dict: ``odom_t`` (ns), ``odom`` (n x 2: v, omega), ``detection_t``
    (ns), ``detection`` (m x 2: depth, bearing), and, when the bag has the
    command topic, ``cmd_t`` (ns) and ``cmd`` (k x 2). A ValueError names the
    topic of a missing topic, a wrong type, unordered stamps, a detection in
    another frame or a value that is not finite.
    """
    Reader, _, _, ts = _rosbags()
    names = dict(TOPICS, **(topics or {}))
    path = pathlib.Path(path)
    if not path.is_dir() or not (path / "metadata.yaml").exists():
        raise ValueError(f"BAG: {str(path)!r} is not a rosbag2 folder (a directory with metadata.yaml)")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:  # rosbags' own errors: an unreadable or corrupt bag
        raise ValueError(f"BAG: cannot read {str(path)!r} ({exc})") from None
    try:
        types = {c.topic: c.msgtype for c in reader.connections}
        for key in ("odom", "detection", "cmd_vel"):
            topic = names[key]
            if topic not in types:
                if key == "cmd_vel":
                    continue
                raise ValueError(f"{topic}: not in the bag (it has {', '.join(sorted(types)) or 'no topics'})")
            if types[topic] != TYPES[key]:
                raise ValueError(f"{topic}: type {types[topic]}, expected {TYPES[key]}")
        rows = {"odom": [], "detection": [], "cmd_vel": []}
        wanted = {names[k]: k for k in rows}
        connections = [c for c in reader.connections if c.topic in wanted]
        for connection, timestamp, raw in reader.messages(connections=connections):
            key = wanted[connection.topic]
            message = ts.deserialize_cdr(raw, connection.msgtype)
            if key == "odom":
                w = message.twist.twist
                rows[key].append((_stamp(message), w.linear.x, w.angular.z))
            elif key == "detection":
                if message.header.frame_id != base_frame:
                    raise ValueError(f"{connection.topic}: detections must be in the frame {base_frame!r}, "
                                     f"got {message.header.frame_id!r}")
                p = message.point
                rows[key].append((_stamp(message), math.hypot(p.x, p.y), math.atan2(p.y, p.x)))
            else:
                rows[key].append((timestamp, message.linear.x, message.angular.z))
    finally:
        reader.close()
    out = {}
    for key, prefix in (("odom", "odom"), ("detection", "detection"), ("cmd_vel", "cmd")):
        topic = names[key]
        if key == "cmd_vel" and topic not in types:
            continue
        if not rows[key]:
            if key == "cmd_vel":
                continue
            raise ValueError(f"{topic}: no messages")
        stamps = np.array([r[0] for r in rows[key]], dtype=np.int64)
        values = np.array([r[1:] for r in rows[key]], dtype=float)
        if not np.all(np.isfinite(values)):
            i = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
            raise ValueError(f"{topic}: message {i} holds a value that is not finite")
        if key == "detection" and np.any(values[:, 0] <= 0):
            raise ValueError(f"{topic}: a detection at the robot's own position (depth 0)")
        out[f"{prefix}_t"], out[prefix] = _increasing(topic, stamps), values
    return out


def replay(path, scenario=None, topics=None, base_frame=BASE):
    """Run the filter and the controller on a bag's detections and odometry.

    ``scenario`` gives the controller's and filter's configuration (the
    default scenario's by default); ``topics`` overrides names of
    :data:`TOPICS` (keys ``odom``, ``detection``, ``cmd_vel``). Returns a
    :class:`Replay`.
    """
    from interception.export.c import Step, defaults, parameter_layout, variant

    data = read(path, topics, base_frame)
    step = Step(scenario)
    T = float(dict(zip(parameter_layout(variant(scenario)[6]).names, defaults(scenario)[0]))["T"])
    odom_t = data["odom_t"]
    if len(odom_t) > 1:
        dt = np.diff(odom_t) * 1e-9
        off = np.flatnonzero(np.abs(dt - T) > PERIOD_TOLERANCE * T)
        if off.size:
            i = int(off[0]) + 1
            raise ValueError(f"{dict(TOPICS, **(topics or {}))['odom']}: messages {i - 1} and {i} are "
                             f"{dt[i - 1]:.4g} s apart; the controller's period T is {T:g} s "
                             f"(+- {PERIOD_TOLERANCE:.0%})")
    # Each step's detection: the latest stamped after the previous step, up to this one.
    index = np.searchsorted(odom_t, data["detection_t"], side="left")
    latest = {}
    for j, k in enumerate(index):
        if k < len(odom_t):
            latest[int(k)] = j
    used = len(latest)
    n = len(odom_t)
    command, estimate, mode = np.zeros((n, 2)), np.zeros((n, 4)), []
    for k in range(n):
        j = latest.get(k)
        v, omega, m = step(None if j is None else tuple(data["detection"][j]), tuple(data["odom"][k]))
        command[k], estimate[k] = (v, omega), step.estimate
        mode.append(m)
    recorded = None
    if "cmd" in data:  # what the robot was commanding at each step (zero before its first command)
        at = np.searchsorted(data["cmd_t"], odom_t, side="right") - 1
        recorded = np.where((at >= 0)[:, None], data["cmd"][np.maximum(at, 0)], 0.0)
    return Replay(odom_t * 1e-9, command, np.array(mode), estimate, recorded, used,
                  int(np.sum(index < n)) - used)


def write_commands(result, path):
    """The replayed commands as CSV: t, v, omega, mode (and the bag's v, omega)."""
    with open(path, "w") as out:
        extra = result.recorded is not None
        out.write("t,v,omega,mode" + (",recorded_v,recorded_omega" if extra else "") + "\n")
        for k, t in enumerate(result.t):
            row = [repr(float(t)), repr(float(result.command[k, 0])), repr(float(result.command[k, 1])),
                   str(result.mode[k])]
            if extra:
                row += [repr(float(result.recorded[k, 0])), repr(float(result.recorded[k, 1]))]
            out.write(",".join(row) + "\n")


def plot(result, path):
    """v and omega replayed, beside the bag's /cmd_vel when it has one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5), constrained_layout=True)
    for i, (ax, label) in enumerate(zip(axes, ("v (m/s)", "omega (rad/s)"))):
        if result.recorded is not None:
            ax.plot(result.t, result.recorded[:, i], color="0.6", lw=3, label="in the bag (/cmd_vel)")
        ax.plot(result.t, result.command[:, i], color="C0", lw=1.2, label="replayed")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best")
    axes[1].set_xlabel("t (s)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
