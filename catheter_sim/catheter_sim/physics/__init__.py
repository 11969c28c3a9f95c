"""The physical catheter on MuJoCo: model, walls and stepping (no rclpy)."""
