"""Reading and writing records: tables (CSV/Parquet) of deck and wave data."""

from specfuse.io.tables import read_table, write_table

__all__ = ["read_table", "write_table"]
