"""Control for the memory test: a bare rclpy raw subscription (reliable, keep-all) on
measurement_set whose callback only prints the size. Its peak memory is what the middleware and
rclpy alone need to hand a serialized message to Python (a reassembly buffer in Fast DDS, rcl's
serialized message, the Python bytes object)."""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from track_dyn_msgs.msg import MeasurementSet


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("bare_raw_subscriber")
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    done = node.create_publisher(String, "bare_received", qos)
    node.create_subscription(MeasurementSet, "measurement_set",
                             lambda data: done.publish(String(data=str(len(data)))), qos, raw=True)
    print("listening", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
