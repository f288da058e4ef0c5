"""Stage 2 path search: A* over the floor grid with feasibility costs, constraints and smoothing."""
