"""Datasets: the HDF5 format, collection and inspection."""

from hypcli.data.schema import DOMAINS, SCHEMA_VERSION, SubgoalDataset, open_dataset, write_dataset

__all__ = ["DOMAINS", "SCHEMA_VERSION", "SubgoalDataset", "open_dataset", "write_dataset"]
