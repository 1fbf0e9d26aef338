"""Shipped DRACO models (installed as draco_cli.models): <category>.onnx + card."""
