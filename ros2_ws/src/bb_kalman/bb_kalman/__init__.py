"""Tilt estimation: the seed 2-state Kalman filter and a complementary filter, publishing /tilt."""
