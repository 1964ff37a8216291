"""The simulated 8-DOF tandem-wing plant: parameters, dynamics, integrators, simulator, env."""
