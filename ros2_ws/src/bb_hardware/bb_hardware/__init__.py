"""balancebot hardware drivers: MPU-6050 over I2C, H-bridge motors and quadrature encoders on GPIO."""
