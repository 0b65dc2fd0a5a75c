"""Policies that run behind a server: occbench is the client, the model lives elsewhere.

``openpi``: openpi's websocket policy protocol (msgpack with numpy arrays).
``lerobot_server``: LeRobot's async-inference policy server (gRPC).
"""
