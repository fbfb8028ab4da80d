"""Experiments: the sweep engine (`sweep`), the stage types it runs (`stages`), and the report and
figures drawn from their run folders (`reporting`)."""
