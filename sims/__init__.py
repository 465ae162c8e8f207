"""Simulations: the Drake grasp station, episodes, the MuJoCo harness and benchmarks."""
