"""What every balancebot node uses, without pybullet: node runner, stamps, quaternion pitch, robot parameters."""
