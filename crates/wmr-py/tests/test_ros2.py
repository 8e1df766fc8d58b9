"""ROS 2 bags written by someone else's code (rosbags, and Foxglove's mcap
for the zstd and lz4 chunks), read by `wmr estimate` and `wmr log
from-bag`: the same estimate as the CSV log of the same readings, for
Humble and Jazzy, MCAP (plain, zstd- and lz4-chunked) and sqlite3, wheel
speeds as JointState velocities or positions only."""

import csv
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
JOINTS = "/joint_states:left_wheel_joint,right_wheel_joint"
TOPICS = ["--wheels", JOINTS, "--pose", "/mocap/pose", "--velocity", "/camera/twist"]


@pytest.fixture(scope="session")
def wmr_bin():
    """The `wmr` binary of this checkout (built if missing)."""
    exe = Path(os.environ.get("WMR_BIN", ROOT / "target" / "debug" / "wmr"))
    if not exe.exists():
        subprocess.run(["cargo", "build", "-q", "-p", "wmr"], cwd=ROOT, check=True)
    return str(exe)


def wmr(exe, *args):
    out = subprocess.run([exe, *map(str, args)], capture_output=True, text=True)
    return out


@pytest.fixture(scope="session")
def exported(wmr_bin, tmp_path_factory):
    """An exported paper-line run: its log.csv as columns."""
    d = tmp_path_factory.mktemp("export")
    r = wmr(wmr_bin, "run", "paper-line", "--filter", "ukf", "--seed", 1, "--export-log",
            d / "log", "--out", d / "run", "--no-plots")
    assert r.returncode == 0, r.stderr
    with open(d / "log" / "log.csv") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    head, body = rows[0], rows[1:]
    cols = {h: np.array([float(r[i]) if r[i] else np.nan for r in body]) for i, h in enumerate(head)}
    return d / "log" / "log.csv", cols


def stamp(T, ns):
    return T["builtin_interfaces/msg/Time"](sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def rechunk(bag, compression):
    """The bag's MCAP rewritten by Foxglove's `mcap` writer in chunks of
    `compression` ("zstd" or "lz4"), as `ros2 bag record` writes them
    (rosbags writes no chunks)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapWriter
    src = next(bag.glob("*.mcap"))
    data = src.read_bytes()
    kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}[compression]
    with open(src, "wb") as out:
        w = McapWriter(out, compression=kind, chunk_size=4096)
        w.start(profile="ros2", library="test_ros2")
        import io
        r = make_reader(io.BytesIO(data))
        schemas, channels = {}, {}
        for schema, channel, message in r.iter_messages(log_time_order=False):
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas[schema.id], channel.metadata)
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time,
                          message.sequence)
        w.finish()
    return bag


def write_bag(path, cols, store=Stores.ROS2_HUMBLE, storage=StoragePlugin.MCAP, chunks=None,
              positions_only=False, shift_ns=0, drop_pose=None):
    """The log's readings as a rosbag2 bag: JointState, PoseStamped and
    TwistStamped (world-frame velocities) at the rows' times."""
    ts = get_typestore(store)
    T = ts.types
    if path.exists():
        shutil.rmtree(path)
    w = Writer(path, version=8, storage_plugin=storage)
    with w:
        js = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        ps = w.add_connection("/mocap/pose", "geometry_msgs/msg/PoseStamped", typestore=ts)
        tw = w.add_connection("/camera/twist", "geometry_msgs/msg/TwistStamped", typestore=ts)
        pos = np.zeros(2)
        prev = None
        for k, t in enumerate(cols["t"]):
            ns = round(t * 1e9) + shift_ns
            h = T["std_msgs/msg/Header"](stamp=stamp(T, ns), frame_id="base_link")
            w_l, w_r = cols["omega_l"][k], cols["omega_r"][k]
            if not math.isnan(w_l) or (positions_only and k == 0):
                if positions_only:
                    if prev is not None:
                        pos = pos + np.array([w_l, w_r]) * ((ns - prev) / 1e9)
                    prev = ns
                    m = T["sensor_msgs/msg/JointState"](
                        header=h, name=["left_wheel_joint", "right_wheel_joint"], position=pos.copy(),
                        velocity=np.array([], dtype=np.float64), effort=np.array([], dtype=np.float64))
                else:
                    m = T["sensor_msgs/msg/JointState"](
                        header=h, name=["left_wheel_joint", "right_wheel_joint"],
                        position=np.zeros(2), velocity=np.array([w_l, w_r]),
                        effort=np.array([], dtype=np.float64))
                w.write(js, ns + 1000, ts.serialize_cdr(m, m.__msgtype__))
            if not math.isnan(cols["x"][k]) and not (drop_pose and drop_pose(k)):
                th = cols["theta"][k]
                q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))
                p = T["geometry_msgs/msg/Point"](x=cols["x"][k], y=cols["y"][k], z=0.0)
                m = T["geometry_msgs/msg/PoseStamped"](header=h, pose=T["geometry_msgs/msg/Pose"](position=p, orientation=q))
                w.write(ps, ns + 2000, ts.serialize_cdr(m, m.__msgtype__))
            if not math.isnan(cols["vx"][k]):
                V = T["geometry_msgs/msg/Vector3"]
                tw_m = T["geometry_msgs/msg/Twist"](linear=V(x=cols["vx"][k], y=cols["vy"][k], z=0.0),
                                                    angular=V(x=0.0, y=0.0, z=cols["vtheta"][k]))
                m = T["geometry_msgs/msg/TwistStamped"](header=h, twist=tw_m)
                w.write(tw, ns + 3000, ts.serialize_cdr(m, m.__msgtype__))
    return rechunk(path, chunks) if chunks else path


def estimate(exe, log, out, *flags):
    r = wmr(exe, "estimate", log, "--scenario", "paper-line", "--out", out, "--no-plots", *flags)
    assert r.returncode == 0, r.stderr
    with open(Path(out) / "estimate.csv") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    return {h: np.array([float(r[i]) for r in rows[1:]]) for i, h in enumerate(rows[0])}


def worst(a, b):
    assert a.keys() == b.keys()
    return max(float(np.max(np.abs(a[k] - b[k]) / np.maximum(1.0, np.abs(b[k])))) for k in a)


@pytest.fixture(scope="session")
def reference(wmr_bin, exported, tmp_path_factory):
    log, _ = exported
    return estimate(wmr_bin, log, tmp_path_factory.mktemp("csv") / "est")


CASES = [
    ("humble-mcap", Stores.ROS2_HUMBLE, StoragePlugin.MCAP, None),
    ("jazzy-mcap-zstd", Stores.ROS2_JAZZY, StoragePlugin.MCAP, "zstd"),
    ("humble-mcap-lz4", Stores.ROS2_HUMBLE, StoragePlugin.MCAP, "lz4"),
    ("humble-sqlite", Stores.ROS2_HUMBLE, StoragePlugin.SQLITE3, None),
    ("jazzy-sqlite", Stores.ROS2_JAZZY, StoragePlugin.SQLITE3, None),
]


@pytest.mark.parametrize("name,store,storage,chunks", CASES)
def test_a_bag_estimates_as_its_csv_log(wmr_bin, exported, reference, tmp_path, name, store, storage, chunks):
    _, cols = exported
    bag = write_bag(tmp_path / name, cols, store, storage, chunks)
    ours = estimate(wmr_bin, bag, tmp_path / "est", *TOPICS)
    assert worst(ours, reference) < 1e-12


def test_positions_only_joint_states_are_differenced(wmr_bin, exported, reference, tmp_path):
    _, cols = exported
    bag = write_bag(tmp_path / "pos", cols, positions_only=True)
    ours = estimate(wmr_bin, bag, tmp_path / "est", *TOPICS)
    # Positions summed up to ~300 rad and differenced over 20 ms lose
    # about 1e-12 rad/s per speed.
    assert worst(ours, reference) < 1e-9


def test_shifted_stamps_and_dropped_messages_agree_with_the_same_readings(wmr_bin, exported, tmp_path):
    log, cols = exported
    drop = lambda k: k % 7 == 3  # noqa: E731
    bag = write_bag(tmp_path / "shifted", cols, shift_ns=1_700_000_000_123_456_789, drop_pose=drop)
    ours = estimate(wmr_bin, bag, tmp_path / "est", *TOPICS)
    # The CSV log of the same readings: those pose cells empty.
    text = open(log).read().splitlines()
    out, k = [], -1
    for line in text:
        if line.startswith("#") or line.startswith("t,"):
            out.append(line)
            continue
        k += 1
        f = line.split(",")
        if drop(k):
            f[3:6] = ["", "", ""]
        out.append(",".join(f))
    dropped = tmp_path / "dropped.csv"
    dropped.write_text("\n".join(out) + "\n")
    theirs = estimate(wmr_bin, dropped, tmp_path / "est2")
    assert worst(ours, theirs) < 1e-12


def test_from_bag_writes_the_csv_log(wmr_bin, exported, tmp_path):
    log, cols = exported
    bag = write_bag(tmp_path / "bag", cols, Stores.ROS2_JAZZY, StoragePlugin.SQLITE3)
    out = tmp_path / "from-bag.csv"
    r = wmr(wmr_bin, "log", "from-bag", bag, *TOPICS, "--out", out)
    assert r.returncode == 0, r.stderr
    with open(out) as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    got = {h: np.array([float(r[i]) if r[i] else np.nan for r in rows[1:]]) for i, h in enumerate(rows[0])}
    for k in ("t", "omega_l", "omega_r", "x", "y", "vx", "vy", "vtheta"):
        a, b = got[k], cols[k]
        assert np.array_equal(np.isnan(a), np.isnan(b)), k
        assert np.nanmax(np.abs(a - b)) < 1e-12, k
    d_theta = np.angle(np.exp(1j * (got["theta"] - cols["theta"])))
    assert np.nanmax(np.abs(d_theta)) < 1e-12
    # Nothing is written over a file wmr did not write, and a bad topic
    # writes nothing.
    mine = tmp_path / "mine.csv"
    mine.write_text("precious\n")
    r = wmr(wmr_bin, "log", "from-bag", bag, *TOPICS, "--out", mine)
    assert r.returncode != 0 and mine.read_text() == "precious\n"
    r = wmr(wmr_bin, "log", "from-bag", bag, "--wheels", JOINTS, "--pose", "/nope", "--out",
            tmp_path / "none.csv")
    assert r.returncode != 0 and "/mocap/pose (geometry_msgs/msg/PoseStamped)" in r.stderr
    assert not (tmp_path / "none.csv").exists()


def test_bag_out_reads_back_in_rosbags_and_mcap_ros2(wmr_bin, exported, tmp_path):
    """`wmr estimate --bag-out` writes a rosbag2 MCAP bag that rosbags and
    Foxglove's mcap-ros2-support decode to estimate.csv's values."""
    log, _ = exported
    bag = tmp_path / "estimate-bag"
    est = estimate(wmr_bin, log, tmp_path / "est", "--bag-out", bag)
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import get_types_from_msg
    ts = get_typestore(Stores.ROS2_JAZZY)
    got = {}
    with Reader(bag) as rd:
        assert {c.topic for c in rd.connections} == {
            "/wmr/odometry/filtered", "/wmr/odometry/smoothed", "/wmr/slip/filtered", "/wmr/slip/smoothed"}
        slip = next(c for c in rd.connections if c.msgtype == "wmr_msgs/msg/SlipEstimate")
        ts.register(get_types_from_msg(slip.msgdef.data.split("=" * 80)[0], slip.msgtype))
        for conn, t, raw in rd.messages():
            got.setdefault(conn.topic, []).append(ts.deserialize_cdr(raw, conn.msgtype))
    for which in ("filtered", "smoothed"):
        odo = got[f"/wmr/odometry/{which}"]
        assert len(odo) == len(est["t"])
        x = np.array([m.pose.pose.position.x for m in odo])
        yaw = np.array([2 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w) for m in odo])
        sd_x = np.array([math.sqrt(m.pose.covariance[0]) for m in odo])
        assert np.abs(x - est[f"{which}_x"]).max() < 1e-12
        assert np.abs(np.angle(np.exp(1j * (yaw - est[f"{which}_theta"])))).max() < 1e-12
        assert np.abs(sd_x - est[f"{which}_sd_x"]).max() < 1e-12
        sl = got[f"/wmr/slip/{which}"]
        for k in ("i_l", "i_r", "delta"):
            v = np.array([getattr(m, k) for m in sl])
            assert np.abs(v - est[f"{which}_{k}"]).max() < 1e-12, k
        stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in sl])
        assert np.abs(stamps - est["t"]).max() < 1e-9
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(next(bag.glob("*.mcap")), "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        assert r.get_header().profile == "ros2"
        dec = [m for _, _, _, m in r.iter_decoded_messages(topics=["/wmr/slip/smoothed"])]
    assert np.abs(np.array([m.sd_delta for m in dec]) - est["smoothed_sd_delta"]).max() < 1e-12
    # The bag's metadata.yaml names its file and counts.
    meta = (bag / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in meta and f"message_count: {4 * len(est['t'])}" in meta


def test_tune_on_a_bag_fits_what_it_fits_on_the_csv_log(wmr_bin, exported, tmp_path):
    log, cols = exported
    bag = write_bag(tmp_path / "bag", cols, Stores.ROS2_HUMBLE, StoragePlugin.SQLITE3)
    args = ["--scenario", "paper-line", "--max-iterations", "3"]
    on_bag = wmr(wmr_bin, "tune", bag, *args, *TOPICS)
    on_csv = wmr(wmr_bin, "tune", log, *args)
    assert on_bag.returncode == 0 and on_csv.returncode == 0, on_bag.stderr + on_csv.stderr
    fit = lambda out: [l for l in out.stdout.splitlines() if "=" in l]  # noqa: E731
    assert fit(on_bag) and fit(on_bag) == fit(on_csv)


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_bag_out_inputs_passes_the_recorded_topics_through(wmr_bin, exported, tmp_path, storage):
    """`--bag-out-inputs` copies the mapped topics as recorded: the same
    bytes, decoded by mcap-ros2-support through the schema in the bag (the
    recording's own for MCAP, the built-in definition for sqlite3)."""
    _, cols = exported
    src = write_bag(tmp_path / "in", cols, Stores.ROS2_HUMBLE, storage)
    out = tmp_path / "out-bag"
    estimate(wmr_bin, src, tmp_path / "est", *TOPICS, "--bag-out", out, "--bag-out-inputs")
    from rosbags.rosbag2 import Reader
    recorded, passed = {}, {}
    with Reader(src) as rd:
        for conn, t, raw in rd.messages():
            recorded.setdefault(conn.topic, []).append((t, bytes(raw)))
    with Reader(out) as rd:
        for conn, t, raw in rd.messages():
            if not conn.topic.startswith("/wmr/"):
                passed.setdefault(conn.topic, []).append((t, bytes(raw)))
    assert set(passed) == {"/joint_states", "/mocap/pose", "/camera/twist"}
    for topic, msgs in passed.items():
        assert sorted(msgs) == sorted(recorded[topic]), topic
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(next(out.glob("*.mcap")), "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        js = [m for _, _, _, m in r.iter_decoded_messages(topics=["/joint_states"])]
        tw = [m for _, _, _, m in r.iter_decoded_messages(topics=["/camera/twist"])]
    wheels = cols["omega_l"][~np.isnan(cols["omega_l"])]
    assert np.array_equal(np.sort([m.velocity[0] for m in js]), np.sort(wheels))
    assert len(tw) == np.count_nonzero(~np.isnan(cols["vx"]))
    # A CSV log has no topics to pass through.
    log, _ = exported
    r = wmr(wmr_bin, "estimate", log, "--scenario", "paper-line", "--out", tmp_path / "e3",
            "--no-plots", "--bag-out", tmp_path / "b3", "--bag-out-inputs")
    assert r.returncode != 0 and "CSV log" in r.stderr
    assert not (tmp_path / "b3").exists() and not (tmp_path / "e3").exists()
