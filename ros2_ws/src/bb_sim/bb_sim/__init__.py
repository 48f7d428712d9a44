"""PyBullet simulation of the seed two-wheeled balancing robot: DC gearmotors, ground truth, /clock."""
