"""Sub-commands of the `pacerplus` CLI, one module each."""
