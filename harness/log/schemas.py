"""The log's own protobuf messages (package ``manip``), beside Foxglove's schemas.

Defined here as a FileDescriptorProto rather than a compiled .proto, so no protoc step is
needed; the MCAP file carries their FileDescriptorSet like any protobuf schema, and Foxglove
decodes them from it. Equivalent .proto:

    syntax = "proto3";
    package manip;
    import "google/protobuf/timestamp.proto";
    message JointFriction {              // per joint, beside /joint_states
      google.protobuf.Timestamp timestamp = 1;
      repeated string name = 2;
      repeated double tau_friction = 3;  // N m or N
      repeated bool stuck = 4;           // last: the template writes the flags as the message's last bytes
    }
    message JointTorques {               // the input torques tau
      google.protobuf.Timestamp timestamp = 1;
      repeated string name = 2;
      repeated double tau = 3;
    }
    message Energy {                     // J
      google.protobuf.Timestamp timestamp = 1;
      double kinetic = 2;
      double potential = 3;
      double total = 4;
    }
    message JointLimits {                // the hard stops, beside /joint_states (runs whose arm has stops)
      google.protobuf.Timestamp timestamp = 1;
      repeated string name = 2;
      repeated double tau_limit = 3;     // the stop's reaction, N m or N
      repeated sint32 at_limit = 4;      // -1 on the lower stop, 0 free, +1 on the upper; last, as stuck
    }
    message JointPower {                 // W, per joint (inverse replay)
      google.protobuf.Timestamp timestamp = 1;
      repeated string name = 2;
      repeated double power = 3;         // tau_i qd_i
      repeated double friction_loss = 4; // tau_f_i qd_i
    }
    message ControllerState {            // a controller FMU's signals at a communication point (SSP runs)
      google.protobuf.Timestamp timestamp = 1;
      repeated string name = 2;
      repeated double q = 3;             // the measured state it read
      repeated double qd = 4;
      repeated double q_ref = 5;         // its reference
      repeated double qd_ref = 6;
      repeated double qdd_ref = 7;
      repeated double tau = 8;           // its output, N m or N
    }
"""

from __future__ import annotations

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2

F = descriptor_pb2.FieldDescriptorProto
FIELDS: dict[str, list[tuple[str, int, int]]] = {  # message -> (field, type, label)
    "JointFriction": [
        ("timestamp", F.TYPE_MESSAGE, F.LABEL_OPTIONAL),
        ("name", F.TYPE_STRING, F.LABEL_REPEATED),
        ("tau_friction", F.TYPE_DOUBLE, F.LABEL_REPEATED),
        ("stuck", F.TYPE_BOOL, F.LABEL_REPEATED),
    ],
    "JointTorques": [
        ("timestamp", F.TYPE_MESSAGE, F.LABEL_OPTIONAL),
        ("name", F.TYPE_STRING, F.LABEL_REPEATED),
        ("tau", F.TYPE_DOUBLE, F.LABEL_REPEATED),
    ],
    "Energy": [
        ("timestamp", F.TYPE_MESSAGE, F.LABEL_OPTIONAL),
        ("kinetic", F.TYPE_DOUBLE, F.LABEL_OPTIONAL),
        ("potential", F.TYPE_DOUBLE, F.LABEL_OPTIONAL),
        ("total", F.TYPE_DOUBLE, F.LABEL_OPTIONAL),
    ],
    "JointLimits": [
        ("timestamp", F.TYPE_MESSAGE, F.LABEL_OPTIONAL),
        ("name", F.TYPE_STRING, F.LABEL_REPEATED),
        ("tau_limit", F.TYPE_DOUBLE, F.LABEL_REPEATED),
        ("at_limit", F.TYPE_SINT32, F.LABEL_REPEATED),
    ],
    "JointPower": [
        ("timestamp", F.TYPE_MESSAGE, F.LABEL_OPTIONAL),
        ("name", F.TYPE_STRING, F.LABEL_REPEATED),
        ("power", F.TYPE_DOUBLE, F.LABEL_REPEATED),
        ("friction_loss", F.TYPE_DOUBLE, F.LABEL_REPEATED),
    ],
    "ControllerState": [
        ("timestamp", F.TYPE_MESSAGE, F.LABEL_OPTIONAL),
        ("name", F.TYPE_STRING, F.LABEL_REPEATED),
        *((k, F.TYPE_DOUBLE, F.LABEL_REPEATED) for k in ("q", "qd", "q_ref", "qd_ref", "qdd_ref", "tau")),
    ],
}


def _classes() -> dict[str, Any]:
    fd = descriptor_pb2.FileDescriptorProto(
        name="manip/messages.proto",
        package="manip",
        syntax="proto3",
        dependency=[timestamp_pb2.DESCRIPTOR.name],
    )
    for msg_name, fields in FIELDS.items():
        m = fd.message_type.add(name=msg_name)
        for number, (name, type_, label) in enumerate(fields, start=1):
            f = m.field.add(name=name, number=number, type=type_, label=label, json_name=name)
            if type_ == F.TYPE_MESSAGE:
                f.type_name = ".google.protobuf.Timestamp"
    pool = descriptor_pool.DescriptorPool()
    tfd = descriptor_pb2.FileDescriptorProto()
    timestamp_pb2.DESCRIPTOR.CopyToProto(tfd)
    pool.Add(tfd)
    pool.Add(fd)
    return {name: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"manip.{name}")) for name in FIELDS}


_CLASSES = _classes()
JointFriction = _CLASSES["JointFriction"]
JointTorques = _CLASSES["JointTorques"]
Energy = _CLASSES["Energy"]
JointPower = _CLASSES["JointPower"]
JointLimits = _CLASSES["JointLimits"]
ControllerState = _CLASSES["ControllerState"]
