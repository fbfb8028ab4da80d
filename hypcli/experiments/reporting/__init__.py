"""What is read back from finished runs: the report and its pages, the figures, and the
selection measures."""
