"""Stage 2 path search (DESIGN.md §6): A* over the floor grid with feasibility costs, constraints and smoothing."""
