"""The robot of the 2017 report: its parameters (Table 4, config/robot.yaml) and its URDF."""
