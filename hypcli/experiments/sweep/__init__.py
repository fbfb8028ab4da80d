"""The sweep engine behind `hyp sweep`: a spec's grid of stage cells, planned, run and resumed."""
