"""Search logic of the nested search, free of py_trees: bins, geometry, surveys, the planner."""
