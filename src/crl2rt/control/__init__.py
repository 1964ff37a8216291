"""Control building blocks shared by the env and the edge: CPG, state, cost, controllers."""
