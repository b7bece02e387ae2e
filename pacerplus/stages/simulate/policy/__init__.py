"""The learned tracking policy as the simulate stage runs it: its observation and action layout, the
controller behind the Controller interface, the ONNX runtime (training lives in pacerplus.policy)."""
