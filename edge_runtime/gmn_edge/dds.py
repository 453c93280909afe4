"""ROS 2 topics over plain DDS, no ROS 2 installation: ``--actuator dds[:namespace]`` and
``--camera dds[:topic]`` (``pip install 'gmn-edge[dds]'``: the ``cyclonedds`` binding, whose wheels
bundle the C library).

ROS 2 is DDS on the wire: the ROS topic ``/gmn/cmd_vel`` of type ``geometry_msgs/msg/Twist`` is
the DDS topic ``rt/gmn/cmd_vel`` of type ``geometry_msgs::msg::dds_::Twist_``, serialised as
plain CDR (XCDR1, final extensibility — what the types below get by default). With the same names,
field order, field types and a compatible QoS, a ROS 2 node on the same domain sees these messages
without a bridge. Topics, QoS and what a command publishes come from ``gmn_edge.topics``, the table
the rclpy adapter (``gmn_edge.ros2``) reads too.

The message types mirror the DDS IDL that ROS 2 generates from the ``.msg`` files
(rosidl_generator_dds_idl: ``float64`` -> double, ``int32`` -> long, ``uint32`` -> unsigned long,
``uint8`` -> octet, ``uint8[]`` -> sequence<octet>, ``string`` -> string), field by field in
declaration order — CDR has no field names on the wire, so the order and types are the contract.

Domain: ``ROS_DOMAIN_ID`` when set (as ROS 2 reads it), else Cyclone's default domain (0 unless
``CYCLONEDDS_URI`` names another). Network interface, peers, etc.: ``CYCLONEDDS_URI``, the same
file a ROS 2 machine running rmw_cyclonedds_cpp uses.
"""

import os
import sys
import threading
import time
from dataclasses import dataclass
from typing import Optional

try:
    from cyclonedds.core import InstanceState, Policy, Qos, ReadCondition, SampleState, ViewState, WaitSet
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import byte, float64, int32, sequence, uint32
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
except ImportError as e:  # the callers turn this into "refused to start"
    raise ImportError(f"the dds adapter needs the cyclonedds package: pip install 'gmn-edge[dds]' ({e})") from None

from gmn_edge import topics
from gmn_edge.faults import ActuatorFault
from gmn_edge.sink import Sink

T = topics.dds_type_name


# -- ROS 2 message types (DDS IDL of the .msg definitions; field order = wire order) ---------------
@dataclass
class String_(IdlStruct, typename=T("std_msgs/msg/String")):
    data: str  # string data


@dataclass
class Float64_(IdlStruct, typename=T("std_msgs/msg/Float64")):
    data: float64  # float64 data


@dataclass
class Vector3_(IdlStruct, typename=T("geometry_msgs/msg/Vector3")):
    x: float64
    y: float64
    z: float64


@dataclass
class Twist_(IdlStruct, typename=T("geometry_msgs/msg/Twist")):
    linear: Vector3_
    angular: Vector3_


@dataclass
class Time_(IdlStruct, typename=T("builtin_interfaces/msg/Time")):
    sec: int32
    nanosec: uint32


@dataclass
class Header_(IdlStruct, typename=T("std_msgs/msg/Header")):
    stamp: Time_
    frame_id: str


@dataclass
class Image_(IdlStruct, typename=T("sensor_msgs/msg/Image")):
    header: Header_
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: byte  # uint8 -> octet
    step: uint32  # bytes per row
    data: sequence[byte]  # uint8[] -> sequence<octet>; read and written as one bytes object (below)


def _octet_sequence_as_bytes(cls, field: str) -> bool:
    """Make ``cls.field`` (a sequence<octet>) travel as one ``bytes`` object instead of a list of
    ints — the same bytes on the wire (align 4, uint32 length, the octets), far faster for an
    image (docs/edge_runtime.md, ROS 2). The declared type stays sequence<octet>, so the XTypes
    type object announced in discovery is ROS 2's. Uses the binding's internals: returns False
    (and the slow path stays, still correct) where they differ; a test checks it holds on the
    tested version."""
    try:
        from cyclonedds.idl._machinery import BytesMachine, PlainCdrV2SequenceOfPrimitiveMachine

        cls.__idl__.populate()
        for machine in (cls.__idl__.v1_machine, cls.__idl__.v2_machine):
            if not isinstance(machine.members_machines[field], PlainCdrV2SequenceOfPrimitiveMachine):
                return False
            machine.members_machines[field] = BytesMachine()
        return True
    except Exception:  # noqa: BLE001 - another binding version: keep its own (slow, correct) machine
        return False


IMAGE_DATA_AS_BYTES = _octet_sequence_as_bytes(Image_, "data")


MESSAGE_TYPES = {"action": String_, "cmd_vel": Twist_, "camera_pitch": Float64_}
assert {n: c.__idl_typename__ for n, c in MESSAGE_TYPES.items()} == {n: T(t) for n, t in topics.OUTPUTS.items()}

_participant: Optional[DomainParticipant] = None
_participant_lock = threading.Lock()


def participant() -> DomainParticipant:
    """The process's one DDS participant (sink and camera share it: one peer to discover)."""
    global _participant
    with _participant_lock:
        if _participant is None:
            domain = os.environ.get("ROS_DOMAIN_ID", "").strip()
            try:
                _participant = DomainParticipant(int(domain)) if domain else DomainParticipant()
            except ValueError:
                raise ValueError(f"ROS_DOMAIN_ID={domain!r}: expected an integer domain id") from None
            except Exception as e:  # noqa: BLE001 - DDSException: bad CYCLONEDDS_URI, domain id out of range
                raise ValueError(f"cannot join DDS domain {domain or '(default)'} (check ROS_DOMAIN_ID and "
                                 f"CYCLONEDDS_URI={os.environ.get('CYCLONEDDS_URI', '')!r}): {e}") from None
        return _participant


def output_qos() -> Qos:
    """ROS 2's default profile: reliable, volatile, keep last 10."""
    return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
               Policy.Durability.Volatile, Policy.History.KeepLast(topics.OUTPUT_DEPTH))


def image_qos() -> Qos:
    """Best effort, keep last 1: matches reliable and best-effort camera publishers (topics.py)."""
    return Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(topics.IMAGE_DEPTH))


class DdsSink(Sink):
    """``--actuator dds[:namespace]``: the commands on ``<ns>/action``, ``<ns>/cmd_vel``,
    ``<ns>/camera_pitch`` as ROS 2 messages. A stop waits (≤ 1 s) until every matched reader has
    acknowledged it, so it is delivered before the process exits."""

    ack_timeout_s = 1.0
    match_timeout_s = 2.0

    def __init__(self, namespace: Optional[str] = None) -> None:
        dp = participant()
        self.topics = topics.output_topics(namespace)
        self._writers = {name: DataWriter(dp, Topic(dp, topics.dds_topic_name(ros_topic), MESSAGE_TYPES[name]),
                                          qos=output_qos())
                         for name, ros_topic in self.topics.items()}
        # Volatile, as ROS 2 defaults: what is published before discovery has matched a reader is
        # lost. Give discovery a moment (ms on a LAN) so the first command reaches a listening robot.
        deadline = time.monotonic() + self.match_timeout_s
        while not self.subscribed() and time.monotonic() < deadline:
            time.sleep(0.02)
        if not self.subscribed():
            print(f"gmn-edge: warning: no subscriber on {self.topics['action']} or {self.topics['cmd_vel']} after "
                  f"{self.match_timeout_s:.0f} s (check ROS_DOMAIN_ID and CYCLONEDDS_URI); commands published "
                  "before one appears are lost", file=sys.stderr, flush=True)

    def subscribed(self) -> bool:
        """Whether a reader has matched ``<ns>/action`` or ``<ns>/cmd_vel``."""
        return bool(self._writers["action"].get_matched_subscriptions() or self._writers["cmd_vel"].get_matched_subscriptions())

    def _publish(self, name: str, value) -> None:
        if name == "cmd_vel":
            linear_x, angular_z = value
            sample = Twist_(Vector3_(linear_x, 0.0, 0.0), Vector3_(0.0, 0.0, angular_z))
        else:
            sample = MESSAGE_TYPES[name](value)
        self._writers[name].write(sample)

    def send(self, cmd: dict) -> None:
        try:
            topics.publish_command(cmd, self._publish)
        except Exception as e:  # noqa: BLE001 - DDSException and friends
            raise ActuatorFault(f"dds: {e}") from None

    def stop(self, reason: str, step: Optional[int] = None) -> bool:
        sent = super().stop(reason, step)
        if sent and not self.wait_for_acks(self.ack_timeout_s):
            print(f"gmn-edge: warning: the stop ({reason}) was published but not acknowledged by every matched "
                  f"subscriber within {self.ack_timeout_s:.1f} s", file=sys.stderr, flush=True)
        return sent

    def wait_for_acks(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        try:
            return all(w.wait_for_acks(duration(seconds=max(0.0, deadline - time.monotonic())))
                       for w in self._writers.values())
        except Exception:  # noqa: BLE001 - best effort, like the stop itself
            return False

    def close(self) -> None:
        self._writers.clear()  # the writers are deleted with their last reference


class DdsCamera:
    """``--camera dds[:topic]``: the newest ``sensor_msgs/Image`` on ``rt<topic>`` (default
    ``/camera/image_raw``), same interface as ``FrameSource`` (live). A thread takes the samples as
    they arrive and keeps the newest with its arrival time; ``read`` decodes it (rgb8/bgr8 only)."""

    live = True

    def __init__(self, topic: Optional[str] = None) -> None:
        dp = participant()
        self.spec = topics.image_topic(topic)
        self._reader = DataReader(dp, Topic(dp, topics.dds_topic_name(self.spec), Image_), qos=image_qos())
        self._waitset = WaitSet(dp)
        self._waitset.attach(ReadCondition(self._reader, SampleState.Any | ViewState.Any | InstanceState.Any))
        self._newest = topics.NewestImage(f"dds {self.spec}")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gmn-edge-camera-dds", daemon=True)
        self.frames_delivered = 0

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                self._waitset.wait(duration(milliseconds=100))  # wakes on data, or to check _stop
                # a publisher that goes away leaves an InvalidSample (no data): not a frame
                samples = [x for x in self._reader.take(N=16) if isinstance(x, Image_)]
                if samples:
                    self._newest.put(samples[-1])
        except Exception as e:  # noqa: BLE001 - the consumer reports it as a camera fault
            self._newest.fail(f"dds {self.spec}: {type(e).__name__}: {e}")

    def open(self) -> "DdsCamera":
        self._thread.start()
        return self

    def read(self, timeout: float, newer_than: Optional[float] = None):
        msg = self._newest.take(timeout, newer_than, self.frames_delivered)
        frame = topics.image_to_rgb(msg.encoding, msg.height, msg.width, msg.step, msg.data, f"dds {self.spec}")
        self.frames_delivered += 1
        return frame

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
