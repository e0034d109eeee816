"""ROS 2 bags: a simulated episode written to a bag and replayed gives the
simulation's commands; the bag holds the standard topics; a bad bag is
refused with an error naming the topic."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from interception.simulation import scenarios  # noqa: E402
from interception import bags
from interception.cli import main  # noqa: E402
from interception.export.record import record  # noqa: E402

TS = get_typestore(Stores.ROS2_HUMBLE)


@pytest.fixture(scope="module", params=[0, 3])
def recorded(request, tmp_path_factory):
    scenario = scenarios.get(scenarios.DEFAULT).replace(seed=request.param)
    recording = record(scenario)
    path = tmp_path_factory.mktemp("bag") / "episode"
    bags.write(path, recording)
    return recording, path


def test_replay_gives_the_simulated_commands(recorded):
    recording, path = recorded
    episode = recording.episode
    result = bags.replay(path)
    np.testing.assert_allclose(result.t, episode.t, rtol=0, atol=1e-9)
    assert np.abs(result.command - episode.command).max() <= 1e-9
    assert list(result.mode) == list(episode.mode)
    assert np.abs(result.estimate - episode.estimate).max() <= 1e-9
    assert result.detections == sum(len(d) for d in recording.detections) and result.skipped == 0
    # the bag's /cmd_vel is the simulation's command, so the replay matches it too
    assert result.summary()["max_difference_from_recorded"] <= 1e-9


def _messages(path):
    out = {}
    with Reader(path) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((timestamp, TS.deserialize_cdr(raw, connection.msgtype)))
        types = {c.topic: c.msgtype for c in reader.connections}
        storage = "mcap" if "storage_identifier: mcap" in (path / "metadata.yaml").read_text() else None
    return out, types, storage


def test_the_bag_holds_the_standard_topics(recorded):
    recording, path = recorded
    episode = recording.episode
    messages, types, storage = _messages(path)
    assert storage == "mcap"
    assert types == {bags.TOPICS[k]: bags.TYPES[k] for k in bags.TOPICS}
    n = len(episode.t)
    for key in ("odom", "tf", "cmd_vel", "estimate", "goal"):
        assert len(messages[bags.TOPICS[key]]) == n, key
    odom = [m for _, m in messages["/odom"]]
    assert {(m.header.frame_id, m.child_frame_id) for m in odom} == {("odom", "base_link")}
    pose = np.array([(m.pose.pose.position.x, m.pose.pose.position.y,
                      2 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w)) for m in odom])
    np.testing.assert_allclose(pose, episode.pose, atol=1e-12)
    # the odometry's twist is the command applied over the period before it
    twist = np.array([(m.twist.twist.linear.x, m.twist.twist.angular.z) for m in odom])
    np.testing.assert_array_equal(twist[1:], episode.command[:-1])
    tf = [m.transforms[0] for _, m in messages["/tf"]]
    assert {(t.header.frame_id, t.child_frame_id) for t in tf} == {("odom", "base_link")}
    # detections: the camera's, in base_link, at the frames' times (none while missed)
    used = [d for step in recording.detections for d in step]
    detections = [m for _, m in messages["/person/detection"]]
    assert len(detections) == len(used) < n
    assert {m.header.frame_id for m in detections} == {"base_link"}
    for d, m in zip(used, detections):
        assert math.hypot(m.point.x, m.point.y) == pytest.approx(d.depth, abs=1e-12)
        assert math.atan2(m.point.y, m.point.x) == pytest.approx(d.bearing, abs=1e-12)
        assert m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec == pytest.approx(d.t, abs=1e-9)
    # the estimate and its covariance (position block of P, state order vtx, vty, xi1, xi2)
    estimate = [m for _, m in messages["/person/estimate"]]
    k = n // 2
    assert estimate[k].pose.pose.position.x == episode.estimate[k, 0]
    assert estimate[k].twist.twist.linear.y == episode.estimate[k, 3]
    np.testing.assert_array_equal(np.reshape(estimate[k].pose.covariance, (6, 6))[:2, :2],
                                  recording.covariances[k][2:, 2:])
    goal = messages["/interception/goal"][k][1]
    e, alpha = episode.errors[k, :2]
    assert math.hypot(goal.pose.position.x, goal.pose.position.y) == pytest.approx(e, abs=1e-12)


# ---------------------------------------------------------------- bad bags
def _bag(path, topics):
    """A bag of ``topics``: {name: (msgtype, [(stamp_ns, message), ...])}."""
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, (msgtype, messages) in topics.items():
            connection = writer.add_connection(topic, msgtype, typestore=TS)
            for stamp, message in messages:
                writer.write(connection, stamp, TS.serialize_cdr(message, msgtype))
    return path


def _header(ns, frame):
    T = TS.types
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10 ** 9, nanosec=ns % 10 ** 9),
                                    frame_id=frame)


def _odom(ns, v=0.0, omega=0.0):
    T = TS.types
    pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                       orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    twist = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=v, y=0.0, z=0.0),
                                         angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=omega))
    return T["nav_msgs/msg/Odometry"](
        header=_header(ns, "odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def _point(ns, x, y, frame="base_link"):
    T = TS.types
    return T["geometry_msgs/msg/PointStamped"](header=_header(ns, frame),
                                               point=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0))


STEP = 20_000_000  # 0.02 s, the default period, ns
ODOM = ("nav_msgs/msg/Odometry", [(k * STEP, _odom(k * STEP)) for k in range(10)])
DETECTIONS = ("geometry_msgs/msg/PointStamped", [(k * STEP, _point(k * STEP, 5.0, 1.0)) for k in range(0, 10, 3)])


def test_a_small_bag_replays(tmp_path):
    result = bags.replay(_bag(tmp_path / "ok", {"/odom": ODOM, "/person/detection": DETECTIONS}))
    assert len(result.t) == 10 and result.detections == 4 and result.recorded is None
    assert result.estimate[0, :2] == pytest.approx((5.0, 1.0))
    assert np.all(np.isfinite(result.command))


@pytest.mark.parametrize("topics,message", [
    ({"/person/detection": DETECTIONS}, "/odom: not in the bag"),
    ({"/odom": ODOM}, "/person/detection: not in the bag"),
    ({"/odom": ("geometry_msgs/msg/Twist", []), "/person/detection": DETECTIONS},
     "/odom: type geometry_msgs/msg/Twist, expected nav_msgs/msg/Odometry"),
    ({"/odom": ODOM, "/person/detection": ("geometry_msgs/msg/PoseStamped", [])},
     "/person/detection: type geometry_msgs/msg/PoseStamped, expected geometry_msgs/msg/PointStamped"),
    ({"/odom": ("nav_msgs/msg/Odometry", [(k, _odom(s)) for k, s in enumerate((0, 2 * STEP, STEP, 3 * STEP))]),
      "/person/detection": DETECTIONS}, "/odom: stamps are not in increasing order at message 2"),
    ({"/odom": ODOM, "/person/detection": ("geometry_msgs/msg/PointStamped",
                                           [(0, _point(2 * STEP, 5.0, 1.0)), (1, _point(STEP, 5.0, 1.0))])},
     "/person/detection: stamps are not in increasing order at message 1"),
    ({"/odom": ODOM, "/person/detection": ("geometry_msgs/msg/PointStamped", [(0, _point(0, 5.0, 1.0, "camera"))])},
     "/person/detection: detections must be in the frame 'base_link', got 'camera'"),
    ({"/odom": ("nav_msgs/msg/Odometry", [(k * STEP, _odom(k * STEP, v=math.nan if k == 4 else 0.0))
                                          for k in range(6)]), "/person/detection": DETECTIONS},
     "/odom: message 4 holds a value that is not finite"),
    ({"/odom": ("nav_msgs/msg/Odometry", [(k * 3 * STEP, _odom(k * 3 * STEP)) for k in range(5)]),
      "/person/detection": DETECTIONS}, "/odom: messages 0 and 1 are 0.06 s apart"),
    ({"/odom": ("nav_msgs/msg/Odometry", []), "/person/detection": DETECTIONS}, "/odom: no messages"),
])
def test_a_bad_bag_names_the_topic(tmp_path, topics, message):
    path = _bag(tmp_path / "bad", topics)
    with pytest.raises(ValueError) as error:
        bags.replay(path)
    assert str(error.value).startswith(message)


def test_not_a_bag(tmp_path):
    with pytest.raises(ValueError, match="BAG: .* is not a rosbag2 folder"):
        bags.replay(tmp_path)
    (tmp_path / "metadata.yaml").write_text("not: a bag\n")
    with pytest.raises(ValueError, match="BAG: cannot read"):
        bags.replay(tmp_path)


def test_topic_names_are_configurable(tmp_path):
    path = _bag(tmp_path / "renamed", {"/robot/odom": ODOM, "/people": DETECTIONS})
    result = bags.replay(path, topics={"odom": "/robot/odom", "detection": "/people"})
    assert result.detections == 4


def test_cli_simulate_bag_and_replay(tmp_path, capsys):
    bag = tmp_path / "run"
    assert main(["simulate", "--bag", str(bag), "--json", "--seed", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["bag"] == str(bag)
    out, png = tmp_path / "commands.csv", tmp_path / "replay.png"
    assert main(["replay", str(bag), "--out", str(out), "--plot", str(png), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["max_difference_from_recorded"] <= 1e-9 and report["stopped"]
    rows = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding=None)
    assert len(rows) == report["steps"]
    assert np.abs(rows["v"] - rows["recorded_v"]).max() <= 1e-9
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # an existing folder, and a bag without detections to record
    assert main(["simulate", "--bag", str(bag)]) == 2
    assert "--bag" in capsys.readouterr().err
    assert main(["simulate", "--bag", str(tmp_path / "new"), "--perfect-sensing"]) == 2
    assert "--perfect-sensing" in capsys.readouterr().err
    assert main(["replay", str(tmp_path / "missing")]) == 2
    assert "BAG" in capsys.readouterr().err
