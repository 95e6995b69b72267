"""Pure numerical core: numpy, scipy and Pinocchio only, never rclpy or ROS messages."""
