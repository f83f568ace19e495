"""The QoS profiles of the node's topics and service (rclpy)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LATCHED_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""QoS of the plan topics: the last plan is delivered to late subscribers."""
STREAM_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
"""QoS of the streamed topics (playback, ground-reaction samples in a bag)."""
SERVICE_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_ALL,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""QoS of the plan_gait service: keep every waiting request (rclpy's default keeps the last
10, so that the 11th request waiting behind a solve would silently drop the oldest one)."""
