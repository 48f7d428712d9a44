"""Balance controller (PID and LQR, switchable at run time) with gains designed from the physical model."""
