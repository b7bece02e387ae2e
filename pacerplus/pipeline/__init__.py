"""The top floor: the CLI and its commands, the stage registry, the Snakemake driver and its ETA."""
