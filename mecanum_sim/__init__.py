"""MuJoCo simulation of a Mecanum robot with passive rollers, built from the URDF."""
