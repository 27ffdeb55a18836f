"""Muscle-kinematics polynomials: sampling, AICc term selection, whole-model sets, C code."""
