#!/usr/bin/env python3
"""Reads a rodflow run file with the official Python MCAP tools and checks it against the
expected values the Rust test wrote (tests/python_reader.rs).

usage: read_mcap.py FILE EXPECTED.json

Exit status: 0 all checks passed, 1 a check failed, 77 the Python packages are missing
(`pip install mcap mcap-protobuf-support foxglove-schemas-protobuf`).
"""
import json
import math
import struct
import sys

try:
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap_protobuf.decoder import DecoderFactory
    from foxglove_schemas_protobuf.Grid_pb2 import Grid
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
except ImportError as e:  # the test decides whether this is a failure
    print(f"SKIPPED: Python MCAP packages missing ({e})")
    sys.exit(77)

failures = []


def check(what, reference, measured, tolerance=0.0):
    """Prints reference, measured and tolerance; records a failure if they differ."""
    if isinstance(reference, float) or isinstance(measured, float):
        ok = (math.isnan(reference) and math.isnan(measured)) or abs(reference - measured) <= tolerance
    else:
        ok = reference == measured
    print(f"{'ok  ' if ok else 'FAIL'} {what}: reference {reference!r}, measured {measured!r}, tolerance {tolerance}")
    if not ok:
        failures.append(what)


def field_value(msg, stride_field, fields, index, name):
    """The FLOAT64 field `name` of element `index` of a PointCloud/Grid-like packed buffer."""
    field = next(f for f in fields if f.name == name)
    check(f"{name} field type is FLOAT64", 8, field.type)
    return struct.unpack_from("<d", msg.data, index * stride_field + field.offset)[0]


def main():
    path, expected_path = sys.argv[1], sys.argv[2]
    with open(expected_path) as f:
        exp = json.load(f)

    # 1. Seeking reader: summary, channels, schemas, counts, metadata.
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        check("summary present", True, summary is not None)
        by_topic = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas[ch.schema_id]
            by_topic[ch.topic] = {
                "schema": schema.name,
                "schema_encoding": schema.encoding,
                "message_encoding": ch.message_encoding,
                "count": summary.statistics.channel_message_counts.get(cid, 0),
            }
        check("topics", sorted(exp["channels"]), sorted(by_topic))
        for topic, want in exp["channels"].items():
            check(f"{topic} channel", want, by_topic.get(topic))

        records = [m for m in reader.iter_metadata() if m.name == "rodflow"]
        check("one rodflow metadata record", 1, len(records))
        md = records[0].metadata
        for key, value in exp["metadata"].items():
            check(f"metadata {key}", value, md.get(key))
        scene = json.loads(md["static_scene"])
        check("static_scene walls", exp["wall_count"], len(scene["walls"]))

    # 2. Decoded with mcap-protobuf-support (schemas from the file).
    sph, grid = exp["sphere"], exp["grid"]
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        clouds, grids, scenes = [], [], []
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=["/spheres", "/fluid/slice", "/scene"], log_time_order=False
        ):
            {"/spheres": clouds, "/fluid/slice": grids, "/scene": scenes}[channel.topic].append(
                (message, decoded)
            )
    check("decoded /spheres messages", exp["channels"]["/spheres"]["count"], len(clouds))
    message, cloud = clouds[sph["frame"]]
    check("decoded PointCloud type", "foxglove.PointCloud", cloud.DESCRIPTOR.full_name)
    check("PointCloud frame_id", "world", cloud.frame_id)
    n_points = len(cloud.data) // cloud.point_stride
    check("points in the frame", sph["count"], n_points)
    for name in ["x", "pos_x", "pos_y", "radius", "vx", "qw", "id", "rod"]:
        value = field_value(cloud, cloud.point_stride, cloud.fields, sph["index"], name)
        check(f"sphere {sph['index']} of frame {sph['frame']}: {name}", sph[name], value)
    check(
        "display x = pos_x * length_scale",
        sph["pos_x"] * exp["length_scale"],
        field_value(cloud, cloud.point_stride, cloud.fields, sph["index"], "x"),
        1e-9,
    )
    check("PointCloud log_time (ns)", sph["log_time"], message.log_time)

    message, g = grids[grid["slice"]]
    check("decoded Grid type", "foxglove.Grid", g.DESCRIPTOR.full_name)
    check("Grid column_count", grid["column_count"], g.column_count)
    check("Grid cell_size.x (display units)", grid["cell_size_x"], g.cell_size.x)
    cell = grid["row"] * g.column_count + grid["column"]
    at = grid["row"] * g.row_stride + grid["column"] * g.cell_stride
    for name in ["speed", "pressure", "u_x"]:
        field = next(fl for fl in g.fields if fl.name == name)
        value = struct.unpack_from("<d", g.data, at + field.offset)[0]
        check(f"slice {grid['slice']} cell {cell} {name}", grid[name], value)
    speed = next(fl for fl in g.fields if fl.name == "speed")
    check("solid cell (0, 0) speed is NaN", True, math.isnan(struct.unpack_from("<d", g.data, speed.offset)[0]))

    # 3. The raw bytes parsed with the foxglove_schemas_protobuf classes.
    with open(path, "rb") as f:
        reader = make_reader(f)
        raw = {"/scene": [], "/walls": [], "/spheres": [], "/fluid/slice": [], "/rods": [], "/events": []}
        for schema, channel, message in reader.iter_messages(topics=list(raw), log_time_order=False):
            raw[channel.topic].append(message.data)
    walls = SceneUpdate.FromString(raw["/walls"][0])
    check("the /walls entity", "walls", walls.entities[0].id)
    check("walls: triangle lists (plane + 2 extruded polygons)", exp["wall_triangle_lists"], len(walls.entities[0].triangles))
    check("walls: cylinders", exp["wall_cylinders"], len(walls.entities[0].cylinders))
    rods_scene = SceneUpdate.FromString(raw["/scene"][sph["frame"]])
    check("rod entities per frame", [f"rod/{k}" for k in range(exp["rods"])], [e.id for e in rods_scene.entities])
    rod_entity = rods_scene.entities[sph["rod"]]
    local = sph["index"] - sph["rod"] * exp["spheres_per_rod"]
    check("rod entity sphere size = diameter (display units)", 2 * sph["radius"] * exp["length_scale"], rod_entity.spheres[local].size.x, 1e-9)
    check("rod entity bond line list indices", 2 * (exp["spheres_per_rod"] - 1), len(rod_entity.lines[0].indices))
    raw_cloud = PointCloud.FromString(raw["/spheres"][sph["frame"]])
    # The decoder builds its classes from the file's own descriptors: compare by content.
    check("raw PointCloud fields == decoded", [f.name for f in cloud.fields], [f.name for f in raw_cloud.fields])
    check("raw PointCloud data == decoded", True, raw_cloud.data == cloud.data)
    check("raw PointCloud re-encodes to the file's bytes", True, raw_cloud.SerializeToString() == raw["/spheres"][sph["frame"]])
    raw_grid = Grid.FromString(raw["/fluid/slice"][grid["slice"]])
    check("raw Grid data == decoded", True, raw_grid.data == g.data and raw_grid.row_stride == g.row_stride)
    check("raw Grid pose == decoded", True, raw_grid.pose.SerializeToString() == g.pose.SerializeToString())
    rods = json.loads(raw["/rods"][exp["rod_scalars"]["message"]])
    check("/rods max_curvature", exp["rod_scalars"]["max_curvature"], rods["rods"][1]["max_curvature"])
    check("/rods time (SI)", exp["rod_scalars"]["time"], rods["time"])
    events = [json.loads(d) for d in raw["/events"]]
    check("/events kinds", exp["event_kinds"], [e["kind"] for e in events])

    # 4. The truncated copy, read linearly (no summary).
    trunc = exp["truncated"]
    counts, last_cloud, error = {}, None, None
    channels = {}
    with open(trunc["path"], "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    topic = channels[record.channel_id]
                    counts[topic] = counts.get(topic, 0) + 1
                    if topic == "/spheres":
                        last_cloud = PointCloud.FromString(record.data)
        except Exception as e:  # the cut: reading stops here
            error = type(e).__name__
    print(f"truncated copy: reading stopped with {error}")
    check("truncated copy ends in an error", True, error is not None)
    check("truncated copy /spheres messages", trunc["frames"], counts.get("/spheres", 0))
    check("truncated copy /frames messages", trunc["frames"], counts.get("/frames", 0))
    check("truncated copy last frame's points", sph["count"], len(last_cloud.data) // last_cloud.point_stride)

    if failures:
        print(f"{len(failures)} check(s) failed: {failures}")
        return 1
    print("all Python checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
