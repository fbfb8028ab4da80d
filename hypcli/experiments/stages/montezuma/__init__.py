"""The Montezuma experiments: classifier cells (Figure 2), ladder-option cells (Figures 3 and 4),
the diversity study, and the two commands that run their grids."""
