"""A folder put on Snakemake's PYTHONPATH by the driver: Snakemake finds plug-ins only as top-level
packages named snakemake_<kind>_plugin_<name>, so ours lie here (and nothing else of the project does)."""
