"""Log formats: reading and writing driving logs (Waymo Open Dataset v2 Parquet)."""
