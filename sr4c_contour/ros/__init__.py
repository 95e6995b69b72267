"""ROS glue without math: QoS profiles, message conversions, parameter declaration."""
