"""Simulated affordance crops rendered with MuJoCo from the sim bridge's object library."""
