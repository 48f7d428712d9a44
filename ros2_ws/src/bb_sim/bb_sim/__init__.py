"""PyBullet simulation of the report's two-wheeled balancing robot: DC gearmotors, ground truth, /clock."""
