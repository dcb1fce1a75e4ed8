"""ROS 2 node ``track_condition_monitor``: a thin adapter over
:class:`track_dyn_ros.io.processor.MeasurementProcessor` (the processing ``track-dyn replay`` uses).

Subscribes ``measurement_set`` (track_dyn_msgs/MeasurementSet); publishes ``decay_rate``
(track_dyn_msgs/DecayRate), ``track_estimate`` (track_dyn_msgs/TrackEstimate) and ``/diagnostics``
(diagnostic_msgs/DiagnosticArray); logs every message it receives and publishes to an MCAP bag,
flushed per message. Validation and the decay rate run in the subscription callback
(milliseconds); estimation runs in a worker thread fed by an unbounded FIFO queue, so a slow fit
neither blocks the subscription nor drops a measurement. See docs/ros.md.

Messages are handled in serialized form: the subscription takes the CDR bytes as received
(``raw=True``), and outputs are serialized once by :mod:`track_dyn_ros.io.bag`, so the bytes
published are exactly the bytes logged.
"""
from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import ParameterDescriptor
from std_msgs.msg import String
from track_dyn_msgs.msg import DecayRate, DiscrepancyReport, MeasurementSet, TrackEstimate

from track_dyn_ros.io import bag, convert
from track_dyn_ros.io.processor import (
    DECAY_RATE_TOPIC,
    DIAGNOSE_REQUEST_TOPIC,
    DIAGNOSTICS_TOPIC,
    DISCREPANCY_REPORT_TOPIC,
    MEASUREMENT_SET_TOPIC,
    TRACK_ESTIMATE_TOPIC,
    DiagnosticLevel,
    EstimationRequest,
    Estimator,
    MeasurementProcessor,
    Output,
    ProcessorSettings,
    default_estimator,
)

NODE_NAME = "track_condition_monitor"


def default_log_path() -> str:
    """rosbag2-style name in the working directory: track_condition_monitor_YYYY_MM_DD-HH_MM_SS."""
    return time.strftime(f"{NODE_NAME}_%Y_%m_%d-%H_%M_%S")


class TrackConditionMonitor(Node):
    """Validates hammer-test measurement sets, publishes their decay rates, track estimates and
    diagnostics. ``estimator_factory(settings)`` gives the model fit (an :class:`Estimator`) or
    None (parameter estimator:=none), in which case every estimate says that estimation is off."""

    def __init__(self, *, estimator_factory: Callable[[ProcessorSettings], Estimator | None] = default_estimator) -> None:
        super().__init__(NODE_NAME)
        self.declare_parameter("track_preset", "", ParameterDescriptor(
            description="parameter preset or TOML file the fit starts from (track_a, track_b); "
                        "empty: the one each set's track_id names"))
        self.declare_parameter("model_variant", "flexible_sleeper", ParameterDescriptor(
            description="track model variant to fit"))
        self.declare_parameter("fit_options", "{}", ParameterDescriptor(
            description="options of the fit, as a JSON object"))
        self.declare_parameter("level_floor_db", -15.0, ParameterDescriptor(
            description="EN 15461 level floor for the decay rate, dB relative to the point FRF"))
        self.declare_parameter("queue_depth", 100, ParameterDescriptor(
            description="DDS history depth (keep_last) of subscription and publishers; 0 = keep_all"))
        self.declare_parameter("log_path", "", ParameterDescriptor(
            description="MCAP log: a .mcap file or a bag directory; empty = "
                        "./track_condition_monitor_<date-time>"))
        self.declare_parameter("estimator", "fit", ParameterDescriptor(
            description="'fit': fit the track model to every accepted set; 'none': decay rates only"))
        self.declare_parameter("diagnose_threshold_db", 0.0, ParameterDescriptor(
            description="run the discrepancy workflow when an estimate's rms residual exceeds this, dB "
                        "(0 = only on a diagnose_request)"))
        self.declare_parameter("shutdown_timeout_s", 30.0, ParameterDescriptor(
            description="on shutdown, how long to wait for queued estimations to finish, s"))

        fit_options_text = self._param("fit_options")
        try:
            fit_options = json.loads(fit_options_text or "{}")
            if not isinstance(fit_options, dict):
                raise ValueError("not a JSON object")
        except ValueError as error:
            raise ValueError(f"parameter fit_options: must be a JSON object ({error}): {fit_options_text!r}") from None
        settings = ProcessorSettings(track_preset=self._param("track_preset"),
                                     model_variant=self._param("model_variant"), fit_options=fit_options,
                                     level_floor_db=float(self._param("level_floor_db")), node_name=NODE_NAME,
                                     diagnose_threshold_db=float(self._param("diagnose_threshold_db")),
                                     estimator=str(self._param("estimator")))
        estimator = estimator_factory(settings)
        self._processor = MeasurementProcessor(settings, estimator=estimator,
                                               clock=lambda: self.get_clock().now().nanoseconds)
        self._shutdown_timeout_s = float(self._param("shutdown_timeout_s"))

        depth = int(self._param("queue_depth"))
        if depth < 0:
            raise ValueError(f"parameter queue_depth: must be >= 0 (got {depth})")
        self.qos = QoSProfile(
            history=HistoryPolicy.KEEP_ALL if depth == 0 else HistoryPolicy.KEEP_LAST,
            depth=max(depth, 1), reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        self._bag_qos = bag.QosProfile(history="keep_all" if depth == 0 else "keep_last", depth=depth)

        log_path = self._param("log_path") or default_log_path()
        self._log = bag.BagWriter(log_path, flush_each_message=True)
        self.log_file = self._log.mcap_path
        self._publish_lock = threading.Lock()

        self._output_publishers = {
            DECAY_RATE_TOPIC: self.create_publisher(DecayRate, DECAY_RATE_TOPIC, self.qos),
            TRACK_ESTIMATE_TOPIC: self.create_publisher(TrackEstimate, TRACK_ESTIMATE_TOPIC, self.qos),
            DIAGNOSTICS_TOPIC: self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, self.qos),
            DISCREPANCY_REPORT_TOPIC: self.create_publisher(DiscrepancyReport, DISCREPANCY_REPORT_TOPIC, self.qos),
        }
        self._last_request: EstimationRequest | None = None
        self._requests: queue.Queue[tuple | None] = queue.Queue()
        self._worker = threading.Thread(target=self._estimation_worker, name="estimation", daemon=True)
        self._worker.start()
        self._decode = bag.deserializer_for(convert.MEASUREMENT_SET_TYPE)
        self._subscription = self.create_subscription(
            MeasurementSet, MEASUREMENT_SET_TOPIC, self._on_measurement_set, self.qos, raw=True)
        self._diagnose_subscription = self.create_subscription(
            String, DIAGNOSE_REQUEST_TOPIC, self._on_diagnose_request, self.qos)
        self.get_logger().info(
            f"listening on {self._subscription.topic_name}; logging to {self.log_file}; estimator: "
            f"{'none (estimation switched off)' if estimator is None else estimator}")

    def _param(self, name: str) -> Any:
        return self.get_parameter(name).value

    # -- callbacks ------------------------------------------------------------------------------

    def _on_measurement_set(self, data: bytes) -> None:
        self._log.write_serialized(self._subscription.topic_name, convert.MEASUREMENT_SET_TYPE, data,
                                   log_time_ns=self.get_clock().now().nanoseconds, qos=self._bag_qos)
        try:
            msg = self._decode(data)
        except Exception as error:  # noqa: BLE001 - undecodable bytes are reported, not fatal
            result = self._processor.reject_undecodable(f"{type(error).__name__}: {error}")
        else:
            result = self._processor.process(msg)
        for output in result.outputs:
            self._publish(output)
        who = "/".join(p for p in (result.identity["site_id"], result.identity["track_id"]) if p) or "?"
        if result.error is not None:
            self.get_logger().error(f"measurement set {who} rejected: {result.error}")
            return
        if result.level == DiagnosticLevel.WARN:
            self.get_logger().warning(f"measurement set {who}: {'; '.join(result.warnings)}")
        self._last_request = result.request
        self._requests.put(("estimate", result.request))

    def _on_diagnose_request(self, msg: String) -> None:
        """Diagnose the last accepted measurement set (msg.data: free text, logged as the reason)."""
        if self._last_request is None:
            self.get_logger().warning("diagnose_request: no accepted measurement set yet")
            return
        self._requests.put(("diagnose", self._last_request, msg.data or "requested"))

    def _estimation_worker(self) -> None:
        while True:
            job = self._requests.get()
            if job is None:
                return
            if job[0] == "estimate":
                outputs = self._processor.estimate(job[1])
            else:
                outputs = self._processor.diagnose(job[1], reason=job[2])
            for output in outputs:
                self._publish(output)

    def _publish(self, output: Output) -> None:
        data = bag.serializer_for(output.type_name)(output.message)
        publisher = self._output_publishers[output.topic]
        with self._publish_lock:   # logged first: whatever a subscriber got is in the log
            if self._log.closed:   # shut down while an estimation was still running
                return
            self._log.write_serialized(publisher.topic_name, output.type_name, data,
                                       log_time_ns=self.get_clock().now().nanoseconds, qos=self._bag_qos)
            publisher.publish(data)

    # -- shutdown -------------------------------------------------------------------------------

    def close(self) -> None:
        """Finish queued estimations (up to shutdown_timeout_s), then close the log."""
        self.destroy_subscription(self._subscription)
        self._requests.put(None)
        self._worker.join(timeout=self._shutdown_timeout_s)
        if self._worker.is_alive():
            self.get_logger().warning(
                f"shutdown: {self._requests.qsize()} queued estimation(s) not finished within "
                f"{self._shutdown_timeout_s} s; their measurement sets are in the log {self.log_file}")
        self._log.close()


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = TrackConditionMonitor()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
