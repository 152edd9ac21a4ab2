"""Helpers shared by every node of the tiltwing stack.

`checks` is pure Python (input validation with messages that name the field and the
allowed range); `params`, `qos` and `runtime` hold the rclpy plumbing: parameters
declared from a spec table with descriptors and ranges, the QoS profiles of the graph
contract, and a main loop that always shuts the executor down cleanly.
"""
