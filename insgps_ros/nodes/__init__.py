"""Thin rclpy nodes (parameters in, topics in/out), the launcher and the demo.

No navigation math lives here: callbacks convert messages and call into insgps_ros.nav / io.
"""
