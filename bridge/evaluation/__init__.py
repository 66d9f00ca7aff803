"""Evaluations and benchmarks: labeling, inverse kinematics, the whole pipeline."""
