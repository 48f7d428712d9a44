"""Simulated MPU-6050 IMU and quantised wheel encoders, each as its own node."""
